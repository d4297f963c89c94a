//! PNG charts for `bench` and `sweep`, drawn with plotters and the bundled DejaVu Sans
//! (so a fresh machine without system fonts draws text too). Each file is rendered under
//! a temporary name and renamed into place.

use plotters::prelude::*;
use std::path::Path;

static FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

/// Makes the bundled DejaVu Sans the `sans-serif` family (once per process).
pub fn register_font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        // The bundled file is a valid font; a failure here would be a packaging bug.
        plotters::style::register_font("sans-serif", FontStyle::Normal, FONT)
            .ok()
            .expect("bundled DejaVu Sans parses");
    });
}

/// One line of a chart: a name and its (x, y) points.
pub struct Series {
    /// Legend label.
    pub label: String,
    /// Points, x ascending.
    pub points: Vec<(f64, f64)>,
}

/// Axis scaling.
#[derive(Clone, Copy, PartialEq, Eq)]
pub enum Axis {
    /// Linear axis.
    Linear,
    /// Base-10 logarithmic axis.
    Log,
}

/// The palette of the charts' lines.
pub const COLORS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(23, 190, 207),
];

/// A short tick label: 4096, 1e6, 0.25.
fn tick(v: f64) -> String {
    let a = v.abs();
    if a >= 1e5 {
        let e = a.log10().floor();
        let m = v / 10f64.powf(e);
        if (m - m.round()).abs() < 0.05 {
            format!("{:.0}e{}", m, e)
        } else {
            format!("{:.1}e{}", m, e)
        }
    } else if a >= 10.0 || a == 0.0 {
        format!("{v:.0}")
    } else if a >= 1.0 {
        format!("{v:.1}")
    } else {
        format!("{v:.2}")
    }
}

fn bounds(series: &[Series], f: impl Fn(&(f64, f64)) -> f64, axis: Axis) -> (f64, f64) {
    let vals = series
        .iter()
        .flat_map(|s| s.points.iter().map(&f))
        .filter(|v| v.is_finite() && (axis == Axis::Linear || *v > 0.0));
    let (lo, hi) = vals.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
        (a.min(v), b.max(v))
    });
    if !lo.is_finite() {
        return (1.0, 10.0);
    }
    match axis {
        Axis::Log => (lo / 1.5, hi * 1.5),
        Axis::Linear => {
            let pad = ((hi - lo) * 0.08).max(hi.abs() * 0.05).max(1e-9);
            ((lo - pad).min(0.0_f64.max(lo - pad)), hi + pad)
        }
    }
}

/// Draws `series` as lines with markers into `target` (a PNG of 1000 × 640 pixels).
pub fn line_chart(
    target: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    x_axis: Axis,
    y_axis: Axis,
    series: &[Series],
) -> Result<(), String> {
    register_font();
    super::atomic::write_via_temporary(target, |tmp| {
        draw(tmp, title, x_label, y_label, x_axis, y_axis, series)
    })
}

fn draw(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    x_axis: Axis,
    y_axis: Axis,
    series: &[Series],
) -> Result<(), String> {
    let root = BitMapBackend::new(path, (1000, 640)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let (x0, x1) = bounds(series, |p| p.0, x_axis);
    let (y0, y1) = bounds(series, |p| p.1, y_axis);
    let mut builder = ChartBuilder::on(&root);
    builder
        .caption(title, ("sans-serif", 26))
        .margin(20)
        .x_label_area_size(50)
        .y_label_area_size(80);
    // plotters types log and linear ranges differently; one macro body serves all four.
    macro_rules! render {
        ($xr:expr, $yr:expr) => {{
            let mut chart = builder
                .build_cartesian_2d($xr, $yr)
                .map_err(|e| e.to_string())?;
            chart
                .configure_mesh()
                .x_desc(x_label)
                .y_desc(y_label)
                .x_label_formatter(&|v| tick(*v))
                .y_label_formatter(&|v| tick(*v))
                .label_style(("sans-serif", 16))
                .axis_desc_style(("sans-serif", 18))
                .draw()
                .map_err(|e| e.to_string())?;
            for (i, s) in series.iter().enumerate() {
                let color = COLORS[i % COLORS.len()];
                let pts: Vec<(f64, f64)> = s
                    .points
                    .iter()
                    .copied()
                    .filter(|(x, y)| x.is_finite() && y.is_finite())
                    .collect();
                chart
                    .draw_series(LineSeries::new(pts.clone(), color.stroke_width(3)))
                    .map_err(|e| e.to_string())?
                    .label(s.label.clone())
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 24, y)], color.stroke_width(3))
                    });
                chart
                    .draw_series(pts.into_iter().map(|p| Circle::new(p, 5, color.filled())))
                    .map_err(|e| e.to_string())?;
            }
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .label_font(("sans-serif", 16))
                .position(SeriesLabelPosition::UpperLeft)
                .draw()
                .map_err(|e| e.to_string())?;
        }};
    }
    match (x_axis, y_axis) {
        (Axis::Log, Axis::Log) => render!((x0..x1).log_scale(), (y0..y1).log_scale()),
        (Axis::Log, Axis::Linear) => render!((x0..x1).log_scale(), y0..y1),
        (Axis::Linear, Axis::Log) => render!(x0..x1, (y0..y1).log_scale()),
        (Axis::Linear, Axis::Linear) => render!(x0..x1, y0..y1),
    }
    root.present().map_err(|e| e.to_string())?;
    Ok(())
}
