//! The reference path as configuration: its shape, size, timing and what lies past its end.

use super::*;

/// The shape of a reference path.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum Shape {
    /// (s cos ω₀t, s sin ω₀t, h).
    Circle,
    /// (s sin ω₀t, ½ s sin 2ω₀t, h).
    #[cfg_attr(feature = "cli", value(name = "figure8"))]
    Figure8,
    /// (s cos ω₀t, s sin ω₀t, h + 0.3 s sin ω₀t).
    TiltedCircle,
    /// A straight line from (−s, 0, h) to (s, 0, h) flown once in one period, then held at
    /// its end (for obstacle courses between two waypoints).
    Line,
}

impl Shape {
    /// The name used on the command line and in files.
    pub fn name(self) -> &'static str {
        match self {
            Shape::Circle => "circle",
            Shape::Figure8 => "figure8",
            Shape::TiltedCircle => "tilted-circle",
            Shape::Line => "line",
        }
    }
}

impl std::fmt::Display for Shape {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The reference path.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ReferenceConfig {
    /// The path's shape. Default `circle`.
    pub shape: Shape,
    /// Scale s (m): the circle's radius, the figure-8's half width. Default 4.
    pub scale_m: f64,
    /// Altitude h (m) of the path's centre. Default 4.
    pub altitude_m: f64,
    /// Period T (s) of one loop. Default 5.
    pub period_s: f64,
    /// What the horizon sees past the flight's end. Default `continue`.
    pub after_end: ReferenceEnd,
    /// Horizontal shift (m, world x and y) of the whole path, so vehicles of a fleet fly
    /// side by side. Default [0, 0].
    pub offset_m: [f64; 2],
    /// How far along the path (s) the flight starts: the path is sampled at t + phase_s.
    /// Default 0.
    pub phase_s: f64,
    /// For a path that does not loop (a CSV path that never comes back to its start): the
    /// seconds from which the summary's "after" errors count, instead of one period, and
    /// no loops are counted. Default none: the path loops every `period_s`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub settle_s: Option<f64>,
}

/// What the controller's horizon sees past the end of a flight.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ReferenceEnd {
    /// The shape goes on (a periodic shape keeps looping; a line holds its end at rest),
    /// so the last second is flown like any other. Default.
    Continue,
    /// The paper code's padding: the final sample repeated, so in the last second the
    /// vehicle is told to stop dead where the flight ends. For exact reproduction only.
    Hold,
}

impl Default for ReferenceConfig {
    fn default() -> Self {
        Self {
            shape: Shape::Circle,
            scale_m: 4.0,
            altitude_m: 4.0,
            period_s: 5.0,
            after_end: ReferenceEnd::Continue,
            offset_m: [0.0, 0.0],
            phase_s: 0.0,
            settle_s: None,
        }
    }
}

impl ReferenceConfig {
    /// Checks every field; the error names the first bad one.
    pub fn validate(&self) -> Result<(), ConfigError> {
        positive("reference.scale_m", self.scale_m)?;
        finite("reference.altitude_m", self.altitude_m)?;
        positive("reference.period_s", self.period_s)?;
        finite("reference.offset_m[0]", self.offset_m[0])?;
        finite("reference.offset_m[1]", self.offset_m[1])?;
        finite("reference.phase_s", self.phase_s)?;
        if let Some(t) = self.settle_s {
            positive("reference.settle_s", t)?;
        }
        Ok(())
    }
}
