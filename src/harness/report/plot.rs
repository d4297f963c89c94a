//! PNG charts for `bench` and `sweep`, drawn with plotters and the bundled DejaVu Sans
//! (so a fresh machine without system fonts draws text too). Each file is rendered under
//! a temporary name and renamed into place.

use plotters::prelude::*;
use std::path::Path;

static FONT: &[u8] = include_bytes!("../../../assets/fonts/DejaVuSans.ttf");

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

/// The bundled font at `px` pixels, an odd size rounded up to the next even one.
///
/// plotters (0.3.7) sets each glyph's top at `(px / 2 + top) as i32`, where `top` is the
/// glyph's whole-pixel top above the baseline; `as` truncates towards zero, so at an odd
/// size the glyphs that reach above mid-height (digits, capitals) land half a pixel lower
/// than those below it, and a decimal point reads raised ("15·05 s"). At an even size the
/// sum is whole and every glyph sits on one baseline.
pub fn sans(px: u32) -> FontDesc<'static> {
    ("sans-serif", (px + px % 2) as f64).into_font()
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

/// A tick label for a linear axis spanning `span`: as many decimals as a tenth of the span
/// needs, and never `-0.0` (a tick at −1e-16 is at zero).
pub fn linear_tick(v: f64, span: f64) -> String {
    let decimals = if span > 0.0 && span.is_finite() {
        (-(span / 10.0).log10()).ceil().clamp(0.0, 6.0) as usize
    } else {
        2
    };
    let s = format!("{v:.decimals$}");
    if s.trim_start_matches('-')
        .chars()
        .all(|c| c == '0' || c == '.')
    {
        s.trim_start_matches('-').to_string()
    } else {
        s
    }
}

/// Ticks for a log axis over `lo..hi` that label its whole range: 1-2-3-5 per decade over
/// up to two decades, 1-2-5 up to three, powers of ten beyond.
pub fn log_ticks(lo: f64, hi: f64) -> Vec<f64> {
    if !(lo > 0.0 && hi > lo) {
        return Vec::new();
    }
    let decades = (hi / lo).log10();
    let mantissas: &[f64] = if decades <= 2.0 {
        &[1.0, 2.0, 3.0, 5.0]
    } else if decades <= 3.0 {
        &[1.0, 2.0, 5.0]
    } else {
        &[1.0]
    };
    let mut ticks = Vec::new();
    let mut e = lo.log10().floor() as i32;
    while 10f64.powi(e) <= hi {
        for m in mantissas {
            let v = m * 10f64.powi(e);
            if v >= lo && v <= hi {
                ticks.push(v);
            }
        }
        e += 1;
    }
    ticks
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

/// How a legend entry marks its line.
#[derive(Clone, Debug)]
pub enum KeyMark {
    /// A solid line of this colour and width (pixels).
    Line(RGBColor, u32),
    /// A dashed line of this colour and width.
    Dashed(RGBColor, u32),
    /// A solid line with a round marker, as the line charts draw their series.
    LineDot(RGBColor),
    /// A colour ramp, first colour on the left (rollouts coloured by rank).
    Ramp(Vec<RGBColor>),
    /// A small ×: the vehicle.
    Cross(RGBColor),
}

/// One legend entry: its mark and label.
#[derive(Clone, Debug)]
pub struct KeyEntry {
    /// What the entry's line looks like.
    pub mark: KeyMark,
    /// Its label.
    pub label: String,
}

impl KeyEntry {
    /// An entry with `mark` and `label`.
    pub fn new(mark: KeyMark, label: impl Into<String>) -> Self {
        Self {
            mark,
            label: label.into(),
        }
    }
}

/// Draws a legend into `area`, which the caller reserves beside or below the data so that
/// it never covers any. `vertical` stacks the entries; otherwise they flow in rows,
/// centred, wrapping at the area's width. Each mark is drawn in its line's own style.
pub fn draw_key<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    entries: &[KeyEntry],
    font_px: u32,
    vertical: bool,
) -> Result<(), String> {
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    let font: TextStyle = sans(font_px).color(&BLACK);
    let (w, _) = area.dim_in_pixel();
    let mark_w = 28i32;
    let row_h = font_px as i32 + 8;
    let widths: Vec<i32> = entries
        .iter()
        .map(|e| {
            let text = area
                .estimate_text_size(&e.label, &font)
                .map_or(e.label.len() as u32 * font_px / 2, |s| s.0);
            mark_w + 6 + text as i32 + 18
        })
        .collect();
    // Rows of entry indices.
    let mut rows: Vec<Vec<usize>> = vec![Vec::new()];
    let mut used = 0;
    for (i, &ew) in widths.iter().enumerate() {
        let row = rows.last_mut().expect("one row at least");
        if !row.is_empty() && (vertical || used + ew > w as i32) {
            rows.push(vec![i]);
            used = ew;
        } else {
            row.push(i);
            used += ew;
        }
    }
    for (r, row) in rows.iter().enumerate() {
        let total: i32 = row.iter().map(|&i| widths[i]).sum();
        let mut x = if vertical {
            4
        } else {
            ((w as i32 - total) / 2).max(4)
        };
        let yc = 4 + r as i32 * row_h + row_h / 2;
        for &i in row {
            let e = &entries[i];
            let (x0, x1) = (x, x + mark_w);
            match &e.mark {
                KeyMark::Line(c, width) => area
                    .draw(&PathElement::new(
                        vec![(x0, yc), (x1, yc)],
                        c.stroke_width(*width),
                    ))
                    .map_err(err)?,
                KeyMark::Dashed(c, width) => {
                    for d in [0, 11, 22] {
                        area.draw(&PathElement::new(
                            vec![(x0 + d, yc), (x0 + d + 6, yc)],
                            c.stroke_width(*width),
                        ))
                        .map_err(err)?;
                    }
                }
                KeyMark::LineDot(c) => {
                    area.draw(&PathElement::new(
                        vec![(x0, yc), (x1, yc)],
                        c.stroke_width(3),
                    ))
                    .map_err(err)?;
                    area.draw(&Circle::new((x0 + mark_w / 2, yc), 5, c.filled()))
                        .map_err(err)?;
                }
                KeyMark::Ramp(colors) => {
                    for dx in 0..mark_w {
                        let c = colors[(dx as usize * colors.len()) / mark_w as usize];
                        area.draw(&PathElement::new(
                            vec![(x0 + dx, yc - 4), (x0 + dx, yc + 4)],
                            c.stroke_width(1),
                        ))
                        .map_err(err)?;
                    }
                }
                KeyMark::Cross(c) => {
                    let m = (x0 + mark_w / 2, yc);
                    for (dx, dy) in [(6, 6), (6, -6)] {
                        area.draw(&PathElement::new(
                            vec![(m.0 - dx, m.1 - dy), (m.0 + dx, m.1 + dy)],
                            c.stroke_width(2),
                        ))
                        .map_err(err)?;
                    }
                }
            }
            area.draw(&Text::new(
                e.label.clone(),
                (x1 + 6, yc - font_px as i32 / 2 - 1),
                font.clone(),
            ))
            .map_err(err)?;
            x += widths[i];
        }
    }
    Ok(())
}

/// Height (pixels) a horizontal legend of `entries` needs in an area `width` wide.
pub fn key_height(entries: &[KeyEntry], font_px: u32, width: u32) -> u32 {
    // A conservative estimate: DejaVu Sans averages about 0.6 em per character.
    let mut rows = 1;
    let mut used = 0u32;
    for e in entries {
        let ew = 28 + 6 + (e.label.chars().count() as u32 * font_px * 3).div_ceil(5) + 18;
        if used > 0 && used + ew > width {
            rows += 1;
            used = ew;
        } else {
            used += ew;
        }
    }
    8 + rows * (font_px + 8)
}

/// Draws `series` as lines with markers into `target` (a PNG of 1000 × 640 pixels), with
/// the legend below the chart. A log axis is labelled across its whole range; a log x axis
/// is labelled at the data's own x values (the K of a sweep or a bench).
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
    super::atomic::write_via_temporary(target, |path| {
        let size = (1000, 640);
        let root = BitMapBackend::new(path, size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let keys: Vec<KeyEntry> = series
            .iter()
            .enumerate()
            .map(|(i, s)| KeyEntry::new(KeyMark::LineDot(COLORS[i % COLORS.len()]), &s.label))
            .collect();
        let key_h = key_height(&keys, 16, size.0 - 40);
        let (chart_area, key_area) = root.split_vertically(size.1 - key_h);
        draw_key(&key_area.margin(0, 0, 20, 20), &keys, 16, false)?;
        let (x0, x1) = bounds(series, |p| p.0, x_axis);
        let (y0, y1) = bounds(series, |p| p.1, y_axis);
        // The data's x values, once each: a sweep's or a bench's K.
        let mut xs: Vec<f64> = series
            .iter()
            .flat_map(|s| s.points.iter().map(|p| p.0))
            .filter(|x| x.is_finite() && *x > 0.0)
            .collect();
        xs.sort_by(f64::total_cmp);
        xs.dedup();
        let mut builder = ChartBuilder::on(&chart_area);
        builder
            .caption(title, sans(26))
            .margin(20)
            .margin_right(50)
            .x_label_area_size(50)
            .y_label_area_size(80);
        let x_fmt = |v: &f64| {
            if x_axis == Axis::Log && v.fract() == 0.0 && *v < 1e7 {
                format!("{v:.0}")
            } else if x_axis == Axis::Log {
                tick(*v)
            } else {
                linear_tick(*v, x1 - x0)
            }
        };
        let y_fmt = |v: &f64| {
            if y_axis == Axis::Log {
                tick(*v)
            } else {
                linear_tick(*v, y1 - y0)
            }
        };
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
                    .x_label_formatter(&x_fmt)
                    .y_label_formatter(&y_fmt)
                    .label_style(sans(16))
                    .axis_desc_style(sans(18))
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
                        .map_err(|e| e.to_string())?;
                    chart
                        .draw_series(pts.into_iter().map(|p| Circle::new(p, 5, color.filled())))
                        .map_err(|e| e.to_string())?;
                }
            }};
        }
        let log_x = || (x0..x1).log_scale().with_key_points(xs.clone());
        let log_y = || (y0..y1).log_scale().with_key_points(log_ticks(y0, y1));
        match (x_axis, y_axis) {
            (Axis::Log, Axis::Log) => render!(log_x(), log_y()),
            (Axis::Log, Axis::Linear) => render!(log_x(), y0..y1),
            (Axis::Linear, Axis::Log) => render!(x0..x1, log_y()),
            (Axis::Linear, Axis::Linear) => render!(x0..x1, y0..y1),
        }
        root.present().map_err(|e| e.to_string())?;
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_ticks_label_the_whole_range() {
        // bench.png: the GPU line at 2.5–3.3e6, the lanes at 1.6–3.3e7.
        let t = log_ticks(2.5e6 / 1.5, 3.3e7 * 1.5);
        assert_eq!(t, vec![2e6, 3e6, 5e6, 1e7, 2e7, 3e7]);
        assert_eq!(
            log_ticks(1.0, 1e3),
            vec![1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0, 200.0, 500.0, 1e3]
        );
        assert_eq!(log_ticks(1.0, 5.0), vec![1.0, 2.0, 3.0, 5.0]);
    }

    /// The lowest row holding a dark pixel of `text` drawn in `font` on a white buffer.
    fn lowest_ink(text: &str, font: FontDesc<'static>) -> usize {
        let (w, h) = (60u32, 60u32);
        let mut buffer = vec![255u8; (w * h * 3) as usize];
        {
            let root = BitMapBackend::with_buffer(&mut buffer, (w, h)).into_drawing_area();
            root.draw(&Text::new(text, (10, 10), font.color(&BLACK)))
                .unwrap();
            root.present().unwrap();
        }
        let rows = buffer
            .chunks_exact(3)
            .enumerate()
            .filter(|(_, p)| p[0] < 128);
        rows.map(|(i, _)| i / w as usize).max().unwrap()
    }

    #[test]
    fn a_decimal_point_sits_on_the_digits_baseline_at_every_size() {
        register_font();
        // DejaVu's "1" and "." both stand on the baseline: their lowest ink shares a row.
        for px in 10..=30 {
            assert_eq!(
                lowest_ink(".", sans(px)),
                lowest_ink("1", sans(px)),
                "at {px} px"
            );
        }
    }

    #[test]
    fn linear_ticks_never_read_minus_zero() {
        assert_eq!(linear_tick(-1e-16, 8.0), "0.0");
        assert_eq!(linear_tick(-0.0, 20.0), "0");
        assert_eq!(linear_tick(-0.5, 1.0), "-0.5");
        assert_eq!(linear_tick(2.0, 20.0), "2");
    }
}
