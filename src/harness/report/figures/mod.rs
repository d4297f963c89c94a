//! The flight's pictures, like the paper's visualiser: tracking against time, the path from
//! above and the side, the controls with their limits, the best rollouts of chosen steps,
//! and an animation. Everything is drawn headless with plotters and the bundled font, each
//! file under a temporary name renamed into place.

use super::plot::{
    draw_key, key_height, linear_tick, register_font, sans, KeyEntry, KeyMark, COLORS,
};
use super::stroke::{self, Shape};
use crate::config::{ModelConfig, ObstacleConfig, ObstacleKind};
use crate::controller::BatchSnapshot;
use crate::harness::sim::StepRecord;
use crate::reference::Reference;
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

mod animation;
mod fleet;
mod paths;

/// Line clipping belongs to the strokes; re-exported where the figures always had it.
pub use super::stroke::clip_polyline;
pub use animation::*;
pub use fleet::*;
pub use paths::*;

/// Size of the still figures (pixels).
pub const FIGURE_SIZE: (u32, u32) = (1200, 900);
/// Size of the animation's frames (pixels).
pub const GIF_SIZE: (u32, u32) = (640, 640);
/// Length of the animation's trail (positions), as the paper's visualiser.
pub const TRAIL: usize = 150;
/// Steps per animation frame (every 2nd step, as the paper saved them).
pub const STEPS_PER_FRAME: usize = 2;
/// Rollouts drawn per step (the paper's 50 best).
pub const TOP_ROLLOUTS: usize = 50;
/// Arm length for drawing the vehicle (m), centre to rotor, from the paper's model: the
/// vehicle is drawn 0.3 m across, to scale.
pub const ARM_LENGTH_M: f64 = 0.15;
/// Rotor radius for drawing the vehicle (m).
pub const ROTOR_RADIUS_M: f64 = 0.05;

type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;
type Range = std::ops::Range<f64>;
/// A line of a panel: label, colour, dashed, (x, y) points.
type Line<'a> = (&'a str, RGBColor, bool, Vec<(f64, f64)>);

fn err(e: impl std::fmt::Display) -> String {
    e.to_string()
}

/// Renders into `target` through a temporary file; `draw` gets the root area.
fn render_png(
    target: &Path,
    size: (u32, u32),
    draw: impl FnOnce(&Area) -> Result<(), String>,
) -> Result<(), String> {
    register_font();
    super::atomic::write_via_temporary(target, |tmp| {
        let root = BitMapBackend::new(tmp, size).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        draw(&root)?;
        root.present().map_err(err)
    })
}

fn range(values: impl Iterator<Item = f64>) -> Range {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if !lo.is_finite() {
        return 0.0..1.0;
    }
    let pad = ((hi - lo) * 0.06).max(0.05);
    (lo - pad)..(hi + pad)
}

/// A time panel's value axis: the values' range, padded, but never below zero for values
/// that never are (an error, a distance, a thrust), so its axis shows no negative metres.
pub fn value_range(values: impl Iterator<Item = f64>) -> Range {
    let mut lowest = f64::INFINITY;
    let r = range(values.inspect(|&v| {
        if v.is_finite() {
            lowest = lowest.min(v);
        }
    }));
    if lowest >= 0.0 && r.start < 0.0 {
        0.0..r.end
    } else {
        r
    }
}

/// Widens the narrower of `x` and `y` about its centre so that a plot `pixels` wide and
/// high shows both at the same metres per pixel: circles stay round in a top view.
pub fn equal_aspect(x: Range, y: Range, pixels: (u32, u32)) -> (Range, Range) {
    let (w, h) = (pixels.0.max(1) as f64, pixels.1.max(1) as f64);
    let (sx, sy) = ((x.end - x.start) / w, (y.end - y.start) / h);
    let widen = |r: Range, span: f64| {
        let c = 0.5 * (r.start + r.end);
        (c - 0.5 * span)..(c + 0.5 * span)
    };
    if sx > sy {
        let y = widen(y, sx * h);
        (x, y)
    } else {
        (widen(x, sy * w), y)
    }
}

/// Margin, x-label and y-label sizes of every chart here (pixels).
const MARGIN: u32 = 10;

/// A chart with axes on `area` showing `x` × `y`, labelled; `equal` widens one range first
/// so that both axes have the same metres per pixel (see [`equal_aspect`]).
fn chart_on<'a, 'b>(
    area: &'b Area<'a>,
    x: Range,
    y: Range,
    labels: (u32, u32),
    equal: bool,
) -> Result<ChartContext<'b, BitMapBackend<'a>, Cartesian2d<RangedCoordf64, RangedCoordf64>>, String>
{
    let build = |x: Range, y: Range| {
        ChartBuilder::on(area)
            .margin(MARGIN)
            .x_label_area_size(labels.0)
            .y_label_area_size(labels.1)
            .build_cartesian_2d(x, y)
            .map_err(err)
    };
    if !equal {
        return build(x, y);
    }
    // The plot's size in pixels is known only once the label areas are laid out.
    let pixels = build(x.clone(), y.clone())?.plotting_area().dim_in_pixel();
    let (x, y) = equal_aspect(x, y, pixels);
    build(x, y)
}

/// Axes with tick labels that never read `-0.0`, in `font_px`.
fn mesh(
    chart: &mut ChartContext<'_, BitMapBackend<'_>, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    axes: (&str, &str),
    font_px: u32,
) -> Result<(), String> {
    let (x, y) = (chart.x_range(), chart.y_range());
    let (sx, sy) = (x.end - x.start, y.end - y.start);
    chart
        .configure_mesh()
        .x_desc(axes.0)
        .y_desc(axes.1)
        .x_label_formatter(&|v| linear_tick(*v, sx))
        .y_label_formatter(&|v| linear_tick(*v, sy))
        .label_style(sans(font_px))
        .draw()
        .map_err(err)
}

/// The caption of a panel, drawn above it; returns the area below.
fn titled<'a>(area: &Area<'a>, title: &str, font_px: u32) -> Result<Area<'a>, String> {
    area.titled(title, sans(font_px)).map_err(err)
}

/// The legend entry for a line drawn as `line` draws it.
fn key_of(label: &str, color: RGBColor, dashed: bool) -> KeyEntry {
    if dashed {
        KeyEntry::new(KeyMark::Dashed(color, 2), label)
    } else {
        KeyEntry::new(KeyMark::Line(color, 2), label)
    }
}

/// The dashes of a dashed line: 8 pixels drawn, 5 left out.
const DASH: (f64, f64) = (8.0, 5.0);

/// Draws one path of a view: solid 2 px, or dashed 2 px; cut at the plot's border.
fn draw_line(
    chart: &mut ChartContext<'_, BitMapBackend<'_>, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    color: RGBColor,
    dashed: bool,
    pts: &[(f64, f64)],
) -> Result<(), String> {
    let dash = dashed.then_some(DASH);
    stroke::draw(chart, pts, color.stroke_width(2), dash, Shape::Path)
}

/// Width of the legend column beside each time panel (pixels).
const KEY_COLUMN: u32 = 150;

/// The stretch of time the zoomed panel beside a long flight's time panel shows: its last
/// 20 s (four loops of the presets' 5 s period).
pub const ZOOM_S: f64 = 20.0;
/// Flights longer than this (s) get the zoomed panel: drawn whole, their loops merge into
/// a band.
pub const ZOOM_AFTER_S: f64 = 60.0;
/// The zoomed window's shade in the whole-flight panel.
const ZOOM_SHADE: RGBColor = RGBColor(255, 226, 160);

/// One panel of `lines` against time, each (label, colour, dashed, points), with its legend
/// in a column to the right of the plot, where it covers nothing; an empty label stays out
/// of the legend. A flight over [`ZOOM_AFTER_S`] is drawn whole on the left, with its last
/// [`ZOOM_S`] shaded there and drawn again, zoomed, on the right.
fn time_panel(area: &Area, title: &str, y_label: &str, lines: &[Line<'_>]) -> Result<(), String> {
    let area = titled(area, title, 20)?;
    let (w, _) = area.dim_in_pixel();
    let (plots, key) = area.split_horizontally(w - KEY_COLUMN);
    let times = || lines.iter().flat_map(|l| l.3.iter().map(|p| p.0));
    let (first, last) = times()
        .filter(|t| t.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), t| {
            (a.min(t), b.max(t))
        });
    if last - first > ZOOM_AFTER_S {
        let (whole, zoom) = plots.split_horizontally(plots.dim_in_pixel().0 * 3 / 5);
        let from = last - ZOOM_S;
        let shade = from..last;
        let desc = format!("time (s); shaded: the last {ZOOM_S:.0} s, zoomed at right");
        series_plot(&whole, lines, (&desc, y_label), Some(shade))?;
        let window: Vec<Line<'_>> = lines
            .iter()
            .map(|(label, color, dashed, pts)| {
                let inside = pts.iter().copied().filter(|p| p.0 >= from).collect();
                (*label, *color, *dashed, inside)
            })
            .collect();
        let desc = format!("time (s): the last {ZOOM_S:.0} s");
        series_plot(&zoom, &window, (&desc, y_label), None)?;
    } else {
        series_plot(&plots, lines, ("time (s)", y_label), None)?;
    }
    let keys: Vec<KeyEntry> = lines
        .iter()
        .filter(|l| !l.0.is_empty())
        .map(|l| key_of(l.0, l.1, l.2))
        .collect();
    draw_key(&key.margin(MARGIN, 0, 0, 0), &keys, 14, true)
}

/// The axes and `lines` of a time panel on `area`, over the lines' own ranges, with the
/// times in `shade` shaded behind them. Each line is thinned to what its pixel columns
/// show, its extremes kept ([`stroke::decimate_columns`]).
fn series_plot(
    area: &Area,
    lines: &[Line<'_>],
    axes: (&str, &str),
    shade: Option<Range>,
) -> Result<(), String> {
    let t = range(lines.iter().flat_map(|l| l.3.iter().map(|p| p.0)));
    let y = value_range(lines.iter().flat_map(|l| l.3.iter().map(|p| p.1)));
    let mut chart = chart_on(area, t, y.clone(), (35, 60), false)?;
    mesh(&mut chart, axes, 14)?;
    if let Some(s) = shade {
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [(s.start, y.start), (s.end, y.end)],
                ZOOM_SHADE.mix(0.5).filled(),
            )))
            .map_err(err)?;
    }
    for (_, color, dashed, pts) in lines {
        let dash = dashed.then_some(DASH);
        stroke::draw(&chart, pts, color.stroke_width(2), dash, Shape::Series)?;
    }
    Ok(())
}

fn series(records: &[StepRecord], f: impl Fn(&StepRecord) -> f64) -> Vec<(f64, f64)> {
    records.iter().map(|r| (r.t, f(r))).collect()
}

/// `tracking.png`: x and y against their references, z against its reference, and the
/// position error, against time (the paper's performance figure).
pub fn tracking(target: &Path, records: &[StepRecord]) -> Result<(), String> {
    render_png(target, FIGURE_SIZE, |root| {
        let panels = root.split_evenly((3, 1));
        let grey = RGBColor(90, 90, 90);
        time_panel(
            &panels[0],
            "horizontal position",
            "m",
            &[
                ("x", COLORS[0], false, series(records, |r| r.state.p.x)),
                ("x ref", grey, true, series(records, |r| r.reference.p.x)),
                ("y", COLORS[1], false, series(records, |r| r.state.p.y)),
                (
                    "y ref",
                    RGBColor(150, 60, 60),
                    true,
                    series(records, |r| r.reference.p.y),
                ),
            ],
        )?;
        time_panel(
            &panels[1],
            "altitude",
            "m",
            &[
                ("z", COLORS[2], false, series(records, |r| r.state.p.z)),
                ("z ref", grey, true, series(records, |r| r.reference.p.z)),
            ],
        )?;
        time_panel(
            &panels[2],
            "position error",
            "m",
            &[(
                "|p − p_ref|",
                COLORS[3],
                false,
                series(records, |r| r.position_error_m),
            )],
        )
    })
}

/// `controls.png`: thrust and the three body-rate commands against time, with their limits.
pub fn controls(target: &Path, records: &[StepRecord], model: &ModelConfig) -> Result<(), String> {
    render_png(target, FIGURE_SIZE, |root| {
        let panels = root.split_evenly((4, 1));
        let limit = RGBColor(200, 0, 0);
        let flat = |v: f64| records.iter().map(|r| (r.t, v)).collect::<Vec<_>>();
        time_panel(
            &panels[0],
            "thrust",
            "N",
            &[
                ("F", COLORS[0], false, series(records, |r| r.control[0])),
                ("limits", limit, true, flat(model.thrust_max_n)),
                ("", limit, true, flat(model.thrust_min_n)),
                (
                    "hover m·g",
                    RGBColor(90, 90, 90),
                    true,
                    flat(model.hover_thrust_n()),
                ),
            ],
        )?;
        let r = model.rate_command_limit_rad_s;
        for (i, name) in [
            "roll-rate command ωx",
            "pitch-rate command ωy",
            "yaw-rate command ωz",
        ]
        .iter()
        .enumerate()
        {
            time_panel(
                &panels[i + 1],
                name,
                "rad/s",
                &[
                    (
                        "command",
                        COLORS[i + 1],
                        false,
                        series(records, |rec| rec.control[i + 1]),
                    ),
                    ("limits", limit, true, flat(r)),
                    ("", limit, true, flat(-r)),
                ],
            )?;
        }
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn equal_aspect_gives_both_axes_the_same_scale() {
        let (x, y) = equal_aspect(-4.0..4.0, -1.0..1.0, (800, 400));
        assert_eq!(x, -4.0..4.0);
        assert!(((y.end - y.start) / 400.0 - 8.0 / 800.0).abs() < 1e-12);
        let (x, y) = equal_aspect(0.0..1.0, 0.0..10.0, (500, 500));
        assert_eq!((x.end - x.start, y), (10.0, 0.0..10.0));
    }

    #[test]
    fn a_flat_side_view_is_stretched_and_says_by_how_much() {
        // The circle at 4 m: 8.5 m of x, 0.1 m of z on a 500 × 450 plot.
        let (x, z, stretch) = side_view(-4.25..4.25, 3.95..4.05, (500, 450));
        assert_eq!((x, z), (-4.25..4.25, 3.95..4.05));
        let s = stretch.expect("stretched");
        assert!((s - (8.5 / 500.0) / (0.1 / 450.0)).abs() < 1e-9, "{s}");
        assert_eq!(stretch_note(s), "z stretched 77× against x");
        assert_eq!(stretch_note(4.26), "z stretched 4.3× against x");
        // The tilted circle: 2.6 m of z fill a third of the plot at equal scales.
        let (x, z, stretch) = side_view(-4.25..4.25, 2.7..5.3, (500, 450));
        assert_eq!(stretch, None);
        assert!(((x.end - x.start) / 500.0 - (z.end - z.start) / 450.0).abs() < 1e-12);
    }

    #[test]
    fn polylines_are_cut_at_the_border_not_pressed_onto_it() {
        let parts = clip_polyline(
            &[(0.0, 0.0), (2.0, 0.0), (2.0, 2.0)],
            &(-1.0..1.0),
            &(-1.0..1.0),
        );
        assert_eq!(parts, vec![vec![(0.0, 0.0), (1.0, 0.0)]]);
        // Out and back in: two parts.
        let parts = clip_polyline(
            &[(0.0, 0.0), (2.0, 0.0), (0.5, 0.5)],
            &(-1.0..1.0),
            &(-1.0..1.0),
        );
        assert_eq!(parts.len(), 2);
        assert!(clip_polyline(&[(5.0, 5.0), (6.0, 6.0)], &(-1.0..1.0), &(-1.0..1.0)).is_empty());
    }
}
