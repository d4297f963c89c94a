//! Lines drawn true to their data. plotters strokes a line wider than one pixel as a
//! single polygon with mitred joins, and where a line turns back on itself (control noise,
//! several steps to a pixel) the inner mitre of that join lands far beyond the data: a
//! thrust that stayed within 10.5–19 N was drawn out to 21 N, with stray dots around it.
//! Here a time series is first thinned per pixel column to the points that show in it
//! (first, lowest, highest, last: the extremes are kept and nothing is interpolated), and
//! every line is cut at each turn sharper than a right angle into pieces stroked on their
//! own, whose joins then reach at most √2 half-widths from the data.

use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

type Chart<'a, 'b> =
    ChartContext<'a, BitMapBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// What a line is, which decides how it may be thinned before it is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Shape {
    /// A series against time (x ascending): thinned by [`decimate_columns`].
    Series,
    /// A path in any direction (a top or side view): thinned to points [`PATH_STEP_PX`]
    /// apart, its ends kept.
    Path,
}

/// How far apart (pixels) the points of a [`Shape::Path`] are drawn: a path of many steps
/// to a pixel, rounded to whole pixels, would otherwise draw as a ragged staircase.
pub const PATH_STEP_PX: i32 = 3;

/// The points of the pixel polyline `line` at least [`PATH_STEP_PX`] from the one kept
/// before, and its last point.
fn thin_path(line: &[(i32, i32)]) -> Vec<(i32, i32)> {
    let mut kept: Vec<(i32, i32)> = Vec::with_capacity(line.len());
    for (i, &p) in line.iter().enumerate() {
        let far = kept
            .last()
            .is_none_or(|q| (p.0 - q.0).pow(2) + (p.1 - q.1).pow(2) >= PATH_STEP_PX * PATH_STEP_PX);
        if far || i + 1 == line.len() {
            kept.push(p);
        }
    }
    kept
}

/// The points of `pts` (x ascending, as a time series) that show when it is drawn
/// `columns` pixels wide over `x`: in each pixel column, its first, lowest, highest and
/// last point, in their order. Every point returned is one of `pts`, so the line drawn
/// through them never leaves the data's range, and each column's lowest and highest point
/// is kept. Points that are not finite are left out.
pub fn decimate_columns(
    pts: &[(f64, f64)],
    x: &std::ops::Range<f64>,
    columns: u32,
) -> Vec<(f64, f64)> {
    let columns = columns.max(1);
    let span = x.end - x.start;
    let column = |v: f64| {
        if span > 0.0 {
            ((v - x.start) / span * columns as f64)
                .floor()
                .clamp(0.0, (columns - 1) as f64) as u32
        } else {
            0
        }
    };
    let finite: Vec<(f64, f64)> = pts
        .iter()
        .copied()
        .filter(|p| p.0.is_finite() && p.1.is_finite())
        .collect();
    let mut kept = Vec::with_capacity(finite.len().min(4 * columns as usize + 4));
    let mut i = 0;
    while i < finite.len() {
        let c = column(finite[i].0);
        let (mut lo, mut hi, mut j) = (i, i, i);
        while j < finite.len() && column(finite[j].0) == c {
            if finite[j].1 < finite[lo].1 {
                lo = j;
            }
            if finite[j].1 > finite[hi].1 {
                hi = j;
            }
            j += 1;
        }
        let mut picks = [i, lo, hi, j - 1];
        picks.sort_unstable();
        let mut last = None;
        for k in picks {
            if last != Some(k) {
                kept.push(finite[k]);
                last = Some(k);
            }
        }
        i = j;
    }
    kept
}

/// Draws `pts` on `chart` in `style`: cut at the plot's border ([`clip_polyline`]),
/// thinned when it is a [`Shape::Series`], dashed `dash` = (on, off) pixels when given, and
/// each segment stroked on its own.
pub fn draw(
    chart: &Chart<'_, '_>,
    pts: &[(f64, f64)],
    style: ShapeStyle,
    dash: Option<(f64, f64)>,
    shape: Shape,
) -> Result<(), String> {
    let err = |e: DrawingAreaErrorKind<_>| e.to_string();
    let (x, y) = (chart.x_range(), chart.y_range());
    let area = chart.plotting_area();
    let columns = area.dim_in_pixel().0;
    let base = area.get_base_pixel();
    let flat = area.strip_coord_spec();
    let pixel = |p: &(f64, f64)| {
        let (px, py) = chart.backend_coord(p);
        (px - base.0, py - base.1)
    };
    for part in clip_polyline(pts, &x, &y) {
        let part = match shape {
            Shape::Series => decimate_columns(&part, &x, columns),
            Shape::Path => part,
        };
        let mut line: Vec<(i32, i32)> = part.iter().map(pixel).collect();
        line.dedup();
        if shape == Shape::Path {
            line = thin_path(&line);
        }
        let strokes = match dash {
            Some((on, off)) => dashes(&line, on, off),
            None => vec![line],
        };
        for piece in strokes.iter().flat_map(|s| pieces(s)) {
            flat.draw(&PathElement::new(piece, style)).map_err(err)?;
        }
    }
    Ok(())
}

/// The pixel polyline `line` cut at every point where it turns by more than a right angle,
/// that point ending one piece and starting the next.
fn pieces(line: &[(i32, i32)]) -> Vec<Vec<(i32, i32)>> {
    let mut out = Vec::new();
    let mut piece: Vec<(i32, i32)> = Vec::new();
    for (i, &p) in line.iter().enumerate() {
        piece.push(p);
        if let (Some(&a), Some(&b)) = (i.checked_sub(1).map(|j| &line[j]), line.get(i + 1)) {
            let (u, v) = ((p.0 - a.0, p.1 - a.1), (b.0 - p.0, b.1 - p.1));
            if u.0 * v.0 + u.1 * v.1 < 0 {
                out.push(std::mem::replace(&mut piece, vec![p]));
            }
        }
    }
    if piece.len() > 1 {
        out.push(piece);
    }
    out
}

/// The dashes of the pixel polyline `line`: `on` pixels drawn, `off` left out, in turn,
/// each dash following the line across its corners.
fn dashes(line: &[(i32, i32)], on: f64, off: f64) -> Vec<Vec<(i32, i32)>> {
    let mut out: Vec<Vec<(i32, i32)>> = Vec::new();
    let mut dash: Vec<(i32, i32)> = Vec::new();
    let (mut drawing, mut left) = (true, on);
    for w in line.windows(2) {
        let (a, b) = (
            (w[0].0 as f64, w[0].1 as f64),
            (w[1].0 as f64, w[1].1 as f64),
        );
        let length = (b.0 - a.0).hypot(b.1 - a.1);
        let at = |s: f64| {
            let f = s / length;
            (
                (a.0 + f * (b.0 - a.0)).round() as i32,
                (a.1 + f * (b.1 - a.1)).round() as i32,
            )
        };
        let mut s = 0.0;
        while s < length {
            let step = left.min(length - s);
            if drawing {
                if dash.is_empty() {
                    dash.push(at(s));
                }
                dash.push(at(s + step));
            }
            s += step;
            left -= step;
            if left <= 0.0 {
                if drawing {
                    out.push(std::mem::take(&mut dash));
                }
                drawing = !drawing;
                left = if drawing { on } else { off };
            }
        }
    }
    if dash.len() > 1 {
        out.push(dash);
    }
    out
}

/// Cuts `pts` to the rectangle `x` × `y`: the parts inside, each ending exactly at the
/// border where the line leaves it (Liang–Barsky per segment). Without this, points outside
/// the plot would be drawn pressed flat against its edge.
pub fn clip_polyline(
    pts: &[(f64, f64)],
    x: &std::ops::Range<f64>,
    y: &std::ops::Range<f64>,
) -> Vec<Vec<(f64, f64)>> {
    let mut parts: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut current: Vec<(f64, f64)> = Vec::new();
    for w in pts.windows(2) {
        let (a, b) = (w[0], w[1]);
        let (dx, dy) = (b.0 - a.0, b.1 - a.1);
        let (mut t0, mut t1) = (0.0f64, 1.0f64);
        let mut visible = true;
        for (p, q) in [
            (-dx, a.0 - x.start),
            (dx, x.end - a.0),
            (-dy, a.1 - y.start),
            (dy, y.end - a.1),
        ] {
            if p == 0.0 {
                if q < 0.0 {
                    visible = false;
                }
            } else {
                let r = q / p;
                if p < 0.0 {
                    t0 = t0.max(r);
                } else {
                    t1 = t1.min(r);
                }
            }
        }
        if !visible || t0 > t1 || !(dx.is_finite() && dy.is_finite()) {
            if current.len() > 1 {
                parts.push(std::mem::take(&mut current));
            }
            current.clear();
            continue;
        }
        let p0 = (a.0 + t0 * dx, a.1 + t0 * dy);
        let p1 = (a.0 + t1 * dx, a.1 + t1 * dy);
        if current.is_empty() || t0 > 0.0 {
            if current.len() > 1 {
                parts.push(std::mem::take(&mut current));
            }
            current = vec![p0];
        }
        current.push(p1);
        if t1 < 1.0 {
            parts.push(std::mem::take(&mut current));
        }
    }
    if current.len() > 1 {
        parts.push(current);
    }
    parts
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A noisy thrust-like series: 8000 steps of 0.05 s, 10.5–19 N, reversing almost every
    /// step (a 400 s flight's controls).
    fn noisy() -> Vec<(f64, f64)> {
        let mut seed = 12345u64;
        (0..8000)
            .map(|i| {
                seed = seed
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                let u = (seed >> 11) as f64 / (1u64 << 53) as f64;
                (0.05 * (i + 1) as f64, 10.5 + 8.5 * u)
            })
            .collect()
    }

    #[test]
    fn decimation_keeps_the_extremes_and_nothing_but_data() {
        let pts = noisy();
        let x = 0.0..400.0;
        let kept = decimate_columns(&pts, &x, 600);
        assert!(
            kept.len() <= 4 * 600,
            "{} points for 600 columns",
            kept.len()
        );
        assert!(
            kept.len() > 2 * 600,
            "every column keeps its lowest and highest"
        );
        let (lo, hi) = pts
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
                (a.min(p.1), b.max(p.1))
            });
        for p in &kept {
            assert!(pts.contains(p), "{p:?} is not a point of the data");
            assert!(p.1 >= lo && p.1 <= hi, "{p:?} outside {lo}..{hi}");
        }
        assert!(kept.windows(2).all(|w| w[0].0 < w[1].0), "in time order");
        assert!(kept.iter().any(|p| p.1 == lo) && kept.iter().any(|p| p.1 == hi));
        // Each column's own extremes are kept.
        let column = |t: f64| ((t / 400.0 * 600.0).floor() as usize).min(599);
        for c in [0, 1, 299, 599] {
            let inside: Vec<_> = pts.iter().filter(|p| column(p.0) == c).collect();
            let kept_in: Vec<_> = kept.iter().filter(|p| column(p.0) == c).collect();
            let extreme =
                |v: &[&(f64, f64)], f: fn(f64, f64) -> f64| v.iter().map(|p| p.1).fold(v[0].1, f);
            assert_eq!(extreme(&inside, f64::min), extreme(&kept_in, f64::min));
            assert_eq!(extreme(&inside, f64::max), extreme(&kept_in, f64::max));
            assert_eq!(
                inside.first(),
                kept_in.first(),
                "column {c} starts as the data"
            );
            assert_eq!(inside.last(), kept_in.last(), "column {c} ends as the data");
        }
        // Sparse data is kept whole; points that are not finite are left out.
        let sparse = [(0.0, 1.0), (100.0, f64::NAN), (200.0, 3.0), (300.0, 2.0)];
        assert_eq!(
            decimate_columns(&sparse, &x, 600),
            vec![(0.0, 1.0), (200.0, 3.0), (300.0, 2.0)]
        );
    }

    /// The rows (top, bottom) of the pixels of exactly `color` in an RGB `buffer` `w` wide.
    fn rows_of(buffer: &[u8], w: usize, color: RGBColor) -> (usize, usize) {
        let rows: Vec<usize> = buffer
            .chunks_exact(3)
            .enumerate()
            .filter(|(_, p)| p == &[color.0, color.1, color.2])
            .map(|(i, _)| i / w)
            .collect();
        (*rows.iter().min().unwrap(), *rows.iter().max().unwrap())
    }

    #[test]
    fn a_dense_noisy_series_is_drawn_within_its_range() {
        let pts = noisy();
        let (w, h) = (700u32, 300u32);
        let color = RGBColor(31, 119, 180);
        let mut buffer = vec![255u8; (w * h * 3) as usize];
        let (top, bottom) = {
            let root = BitMapBackend::with_buffer(&mut buffer, (w, h)).into_drawing_area();
            let chart = ChartBuilder::on(&root)
                .margin(10)
                .build_cartesian_2d(-20.0..420.0, 0.0..25.0)
                .unwrap();
            draw(&chart, &pts, color.stroke_width(2), None, Shape::Series).unwrap();
            root.present().unwrap();
            // Rows of the data's highest and lowest values (19.0 and 10.5 N at most).
            let (hi, lo) = pts.iter().fold((f64::NEG_INFINITY, f64::INFINITY), |a, p| {
                (a.0.max(p.1), a.1.min(p.1))
            });
            (
                chart.backend_coord(&(0.0, hi)).1,
                chart.backend_coord(&(0.0, lo)).1,
            )
        };
        let (first, last) = rows_of(&buffer, w as usize, color);
        // A 2 px stroke reaches one pixel either side of its centre line.
        assert!(
            first as i32 >= top - 1 && last as i32 <= bottom + 1,
            "drawn over rows {first}..={last}, the data over {top}..={bottom}"
        );
        // And the extremes are drawn: the line reaches the data's top and bottom rows (to
        // the pixel that rasterising the stroke's edge may leave out).
        assert!(
            first as i32 <= top + 1 && last as i32 >= bottom - 1,
            "drawn over rows {first}..={last}, the data over {top}..={bottom}"
        );
    }

    #[test]
    fn dashes_alternate_and_follow_corners() {
        let d = dashes(&[(0, 0), (10, 0), (10, 10)], 8.0, 5.0);
        // 0–8 on, 8–13 off (across the corner), 13–21 on, to the end at 20.
        assert_eq!(d, vec![vec![(0, 0), (8, 0)], vec![(10, 3), (10, 10)]]);
        // A dash over a corner follows it.
        let d = dashes(&[(0, 0), (4, 0), (4, 10)], 8.0, 5.0);
        assert_eq!(d[0], vec![(0, 0), (4, 0), (4, 4)]);
    }

    #[test]
    fn lines_are_cut_where_they_turn_back_only() {
        // A staircase (right angles) stays one piece; a spike is cut at its tip.
        let stairs = [(0, 0), (1, 0), (1, 1), (2, 1), (2, 2)];
        assert_eq!(pieces(&stairs), vec![stairs.to_vec()]);
        let spike = [(0, 50), (1, 0), (2, 50), (3, 49)];
        assert_eq!(
            pieces(&spike),
            vec![
                vec![(0, 50), (1, 0)],
                vec![(1, 0), (2, 50)],
                vec![(2, 50), (3, 49)]
            ]
        );
    }
}
