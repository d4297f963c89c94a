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
    let y = range(lines.iter().flat_map(|l| l.3.iter().map(|p| p.1)));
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

/// Outline of an obstacle at time `t`: from above (x–y), or from the side (x–z) with `side`.
fn obstacle_outline(o: &ObstacleConfig, t: f64, side: bool) -> Vec<(f64, f64)> {
    let c = [0, 1, 2].map(|i| o.position_m[i] + o.velocity_m_s[i] * t);
    let r = o.radius_m;
    let ring = |cx: f64, cy: f64| {
        (0..=48)
            .map(|k| {
                let a = std::f64::consts::TAU * k as f64 / 48.0;
                (cx + r * a.cos(), cy + r * a.sin())
            })
            .collect()
    };
    match (side, o.kind) {
        (false, _) => ring(c[0], c[1]),
        (true, ObstacleKind::Sphere) => ring(c[0], c[2]),
        (true, ObstacleKind::Cylinder) => {
            let (z0, z1) = (c[2], c[2] + o.height_m);
            vec![
                (c[0] - r, z0),
                (c[0] + r, z0),
                (c[0] + r, z1),
                (c[0] - r, z1),
                (c[0] - r, z0),
            ]
        }
    }
}

/// The obstacles at time `t`, filled light red with a red outline, from above or the side.
fn draw_obstacles(
    chart: &mut ChartContext<'_, BitMapBackend<'_>, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    obstacles: &[ObstacleConfig],
    t: f64,
    side: bool,
) -> Result<(), String> {
    let (x, y) = (chart.x_range(), chart.y_range());
    for o in obstacles {
        let outline = obstacle_outline(o, t, side);
        let fill = clip_polygon(&outline, &x, &y);
        if fill.len() > 2 {
            chart
                .draw_series(std::iter::once(Polygon::new(
                    fill,
                    RGBColor(255, 200, 200).filled(),
                )))
                .map_err(err)?;
        }
        draw_clipped(chart, &outline, RED.stroke_width(2))?;
    }
    Ok(())
}

/// The part of the closed polygon `pts` inside the rectangle `x` × `y`
/// (Sutherland–Hodgman), so that a fill is cut at the plot's border.
pub fn clip_polygon(pts: &[(f64, f64)], x: &Range, y: &Range) -> Vec<(f64, f64)> {
    type Edge = (
        fn(&(f64, f64), f64) -> bool,
        fn(&(f64, f64), &(f64, f64), f64) -> (f64, f64),
    );
    let at_x =
        |a: &(f64, f64), b: &(f64, f64), v: f64| (v, a.1 + (b.1 - a.1) * (v - a.0) / (b.0 - a.0));
    let at_y =
        |a: &(f64, f64), b: &(f64, f64), v: f64| (a.0 + (b.0 - a.0) * (v - a.1) / (b.1 - a.1), v);
    let edges: [(Edge, f64); 4] = [
        ((|p, v| p.0 >= v, at_x), x.start),
        ((|p, v| p.0 <= v, at_x), x.end),
        ((|p, v| p.1 >= v, at_y), y.start),
        ((|p, v| p.1 <= v, at_y), y.end),
    ];
    let mut poly = pts.to_vec();
    for ((inside, cross), v) in edges {
        let input = std::mem::take(&mut poly);
        for (i, b) in input.iter().enumerate() {
            let a = &input[(i + input.len() - 1) % input.len()];
            match (inside(a, v), inside(b, v)) {
                (true, true) => poly.push(*b),
                (true, false) => poly.push(cross(a, b, v)),
                (false, true) => {
                    poly.push(cross(a, b, v));
                    poly.push(*b);
                }
                (false, false) => {}
            }
        }
    }
    poly
}

/// The legend entry for the obstacles.
fn obstacle_key() -> KeyEntry {
    KeyEntry::new(KeyMark::Line(RED, 2), "obstacles (at t = 0 s)")
}

/// The side view's ranges on a plot `pixels` in size: equal metres per pixel on both
/// axes when the height `z` then still fills a quarter of the plot, and `None`; else `x`
/// and `z` as given, and how many times z's metres per pixel go into x's (the factor by
/// which the picture stretches z, always over 4), for the picture to state.
pub fn side_view(x: Range, z: Range, pixels: (u32, u32)) -> (Range, Range, Option<f64>) {
    let (ex, ez) = equal_aspect(x.clone(), z.clone(), pixels);
    if (z.end - z.start) >= 0.25 * (ez.end - ez.start) {
        return (ex, ez, None);
    }
    let (w, h) = (pixels.0.max(1) as f64, pixels.1.max(1) as f64);
    let stretch = ((x.end - x.start) / w) / ((z.end - z.start) / h);
    (x, z, Some(stretch))
}

/// How the side view's x axis states a stretch of z: "z stretched 16×", "z stretched 4.5×".
pub fn stretch_note(stretch: f64) -> String {
    if stretch >= 10.0 {
        format!("z stretched {stretch:.0}× against x")
    } else {
        format!("z stretched {stretch:.1}× against x")
    }
}

/// `path.png`: the flown path over the reference, from above (x–y, equal scales) and from
/// the side (x–z: equal scales, or z stretched by a factor the x axis states), with the
/// obstacles where they stand at t = 0 (red), and one legend below both. The reference is
/// dashed, thin, on top of the flown line, so that it shows where the two coincide.
pub fn path(
    target: &Path,
    records: &[StepRecord],
    reference: &Reference,
    obstacles: &[ObstacleConfig],
) -> Result<(), String> {
    render_png(target, (1200, 600), |root| {
        let mut keys = vec![
            KeyEntry::new(KeyMark::Line(COLORS[0], 4), "flown"),
            KeyEntry::new(KeyMark::Dashed(BLACK, 2), "reference"),
        ];
        if !obstacles.is_empty() {
            keys.push(obstacle_key());
        }
        let (views, key) = root.split_vertically(600 - key_height(&keys, 16, 1200));
        draw_key(&key, &keys, 16, false)?;
        let panels = views.split_evenly((1, 2));
        let flown =
            |f: &dyn Fn(&StepRecord) -> (f64, f64)| records.iter().map(f).collect::<Vec<_>>();
        let refp = |f: &dyn Fn(&crate::state::State) -> (f64, f64)| {
            reference
                .samples()
                .iter()
                .take(records.len() + 1)
                .map(f)
                .collect::<Vec<_>>()
        };
        for (side, panel) in [false, true].into_iter().zip(panels.iter()) {
            let pick = |p: &nalgebra::Vector3<f64>| (p.x, if side { p.z } else { p.y });
            let path = flown(&|r| pick(&r.state.p));
            let refs = one_loop(&refp(&|s| pick(&s.p)));
            let outlines: Vec<(f64, f64)> = obstacles
                .iter()
                .flat_map(|o| obstacle_outline(o, 0.0, side))
                .collect();
            let all = || path.iter().chain(&refs).chain(&outlines);
            let area = titled(panel, if side { "side view" } else { "top view" }, 20)?;
            let (x, y) = (range(all().map(|p| p.0)), range(all().map(|p| p.1)));
            let (mut chart, x_desc) = if side {
                let pixels = chart_on(&area, x.clone(), y.clone(), (35, 60), false)?
                    .plotting_area()
                    .dim_in_pixel();
                let (x, z, stretch) = side_view(x, y, pixels);
                let desc = stretch.map_or("x (m), equal scales".to_string(), |s| {
                    format!("x (m); {}", stretch_note(s))
                });
                (chart_on(&area, x, z, (35, 60), false)?, desc)
            } else {
                (chart_on(&area, x, y, (35, 60), true)?, "x (m)".to_string())
            };
            mesh(
                &mut chart,
                (&x_desc, if side { "z (m)" } else { "y (m)" }),
                14,
            )?;
            draw_obstacles(&mut chart, obstacles, 0.0, side)?;
            let solid = COLORS[0].stroke_width(4);
            stroke::draw(&chart, &path, solid, None, Shape::Path)?;
            let dashed = BLACK.stroke_width(2);
            stroke::draw(&chart, &refs, dashed, Some(DASH), Shape::Path)?;
        }
        Ok(())
    })
}

/// One loop of a repeating reference path, points closer than 1 cm to the one before
/// dropped. Later loops lie on the first; drawn again, their dashes would fall between the
/// first loop's and the dashed line would read as solid.
pub fn one_loop(points: &[(f64, f64)]) -> Vec<(f64, f64)> {
    let Some(&start) = points.first() else {
        return Vec::new();
    };
    let d = |a: (f64, f64), b: (f64, f64)| (a.0 - b.0).hypot(a.1 - b.1);
    let mut kept = vec![start];
    let mut left = false;
    for &p in &points[1..] {
        left |= d(p, start) > 0.1;
        if left && d(p, start) < 1e-6 {
            kept.push(p);
            break;
        }
        if d(p, *kept.last().expect("not empty")) >= 0.01 {
            kept.push(p);
        }
    }
    kept
}

/// Colour of the i-th best of n rollouts: green (best) to red (worst shown).
fn cost_color(i: usize, n: usize) -> RGBColor {
    let f = if n > 1 {
        i as f64 / (n - 1) as f64
    } else {
        0.0
    };
    RGBColor((40.0 + 200.0 * f) as u8, (180.0 - 140.0 * f) as u8, 60)
}

/// Cuts `pts` to the rectangle `x` × `y`: the parts inside, each ending exactly at the
/// border where the line leaves it (Liang–Barsky per segment). Without this, points outside
/// the plot would be drawn pressed flat against its edge.
pub fn clip_polyline(pts: &[(f64, f64)], x: &Range, y: &Range) -> Vec<Vec<(f64, f64)>> {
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

/// Draws `pts` in `style`, cut to the chart's ranges by [`clip_polyline`], each segment
/// stroked on its own ([`stroke::draw`]).
fn draw_clipped(
    chart: &mut ChartContext<'_, BitMapBackend<'_>, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    pts: &[(f64, f64)],
    style: ShapeStyle,
) -> Result<(), String> {
    stroke::draw(chart, pts, style, None, Shape::Path)
}

fn draw_snapshot(
    chart: &mut ChartContext<'_, BitMapBackend<'_>, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    snap: &BatchSnapshot,
) -> Result<(), String> {
    let xy = |v: &[[f32; 3]]| -> Vec<(f64, f64)> {
        v.iter().map(|p| (p[0] as f64, p[1] as f64)).collect()
    };
    let n = snap.best.len();
    for (i, r) in snap.best.iter().enumerate().rev() {
        draw_clipped(
            chart,
            &xy(&r.positions),
            cost_color(i, n).mix(0.55).stroke_width(1),
        )?;
    }
    draw_clipped(chart, &xy(&snap.reference), BLACK.stroke_width(3))?;
    draw_clipped(chart, &xy(&snap.nominal), COLORS[0].stroke_width(3))
}

/// The legend entries of a snapshot: rank colours, nominal, reference slice.
fn snapshot_keys(n: usize) -> Vec<KeyEntry> {
    vec![
        KeyEntry::new(
            KeyMark::Ramp((0..n.max(2)).map(|i| cost_color(i, n.max(2))).collect()),
            format!("best {n} rollouts, best (green) to worst (red)"),
        ),
        KeyEntry::new(KeyMark::Line(COLORS[0], 3), "nominal prediction"),
        KeyEntry::new(KeyMark::Line(BLACK, 3), "reference slice"),
    ]
}

/// `rollouts.png`: for up to four steps, the best rollouts coloured by cost rank (green
/// best), the nominal's prediction (blue), the reference slice (black) and the obstacles
/// (red) where they stand at that moment, from above with equal scales; one legend below.
pub fn rollouts(
    target: &Path,
    snapshots: &[(usize, BatchSnapshot)],
    records: &[StepRecord],
    obstacles: &[ObstacleConfig],
) -> Result<(), String> {
    let chosen: Vec<&(usize, BatchSnapshot)> = snapshots.iter().take(4).collect();
    render_png(target, FIGURE_SIZE, |root| {
        let n = chosen.first().map_or(TOP_ROLLOUTS, |(_, s)| s.best.len());
        let mut keys = snapshot_keys(n);
        if !obstacles.is_empty() {
            keys.push(KeyEntry::new(KeyMark::Line(RED, 2), "obstacles"));
        }
        let (grid, key) = root.split_vertically(FIGURE_SIZE.1 - key_height(&keys, 16, 1200));
        draw_key(&key, &keys, 16, false)?;
        let panels = grid.split_evenly((2, 2));
        for (panel, (step, snap)) in panels.iter().zip(&chosen) {
            let all = || {
                snap.best
                    .iter()
                    .flat_map(|r| r.positions.iter())
                    .chain(snap.reference.iter())
                    .chain(snap.nominal.iter())
            };
            let x = range(all().map(|p| p[0] as f64));
            let y = range(all().map(|p| p[1] as f64));
            // The snapshot is taken before the step: the record's time less one step.
            let t = records
                .iter()
                .find(|r| r.step == *step)
                .map_or(0.0, |r| r.t - 0.05);
            let area = titled(
                panel,
                &format!("t = {t:.2} s: best {} of the rollouts", snap.best.len()),
                18,
            )?;
            let mut chart = chart_on(&area, x, y, (30, 50), true)?;
            mesh(&mut chart, ("x (m)", "y (m)"), 14)?;
            draw_obstacles(&mut chart, obstacles, t, false)?;
            draw_snapshot(&mut chart, snap)?;
        }
        Ok(())
    })
}

/// The vehicle's two arm segments (X configuration) in world x–y, from its attitude, each
/// rotor [`ARM_LENGTH_M`] from the centre.
fn arms(r: &StepRecord) -> [[(f64, f64); 2]; 2] {
    let q = nalgebra::UnitQuaternion::from_quaternion(r.state.q);
    let c = r.state.p;
    let d = ARM_LENGTH_M * std::f64::consts::FRAC_1_SQRT_2;
    let end = |bx: f64, by: f64| {
        let w = c + q * nalgebra::Vector3::new(bx, by, 0.0);
        (w.x, w.y)
    };
    [[end(d, d), end(-d, -d)], [end(d, -d), end(-d, d)]]
}

/// A 256-colour palette for the animation: a 6×6×6 colour cube, 39 greys, and index 255
/// left transparent (a pixel unchanged since the previous frame).
struct Palette {
    rgb: Vec<u8>,
    lookup: Vec<u8>,
}

/// The palette index GIF frames use for "unchanged since the last frame".
const TRANSPARENT: u8 = 255;

impl Palette {
    fn new() -> Self {
        let mut colors: Vec<[u8; 3]> = Vec::with_capacity(256);
        for r in 0..6u8 {
            for g in 0..6u8 {
                for b in 0..6u8 {
                    colors.push([r * 51, g * 51, b * 51]);
                }
            }
        }
        for i in 0..39u32 {
            let v = (6 + i * 249 / 39) as u8;
            colors.push([v, v, v]);
        }
        colors.push([255, 255, 255]); // 255: transparent; never chosen by `lookup`.
                                      // Nearest colour for every 5-bit-per-channel RGB value, once.
        let mut lookup = vec![0u8; 32 * 32 * 32];
        for (i, slot) in lookup.iter_mut().enumerate() {
            let c = [(i >> 10) & 31, (i >> 5) & 31, i & 31].map(|v| (v * 255 / 31) as i32);
            let mut best = (i32::MAX, 0usize);
            for (k, p) in colors[..255].iter().enumerate() {
                let d: i32 = (0..3).map(|j| (c[j] - p[j] as i32).pow(2)).sum();
                if d < best.0 {
                    best = (d, k);
                }
            }
            *slot = best.1 as u8;
        }
        Self {
            rgb: colors.concat(),
            lookup,
        }
    }

    fn index(&self, p: &[u8]) -> u8 {
        let q = |v: u8| (v as usize) >> 3;
        self.lookup[(q(p[0]) << 10) | (q(p[1]) << 5) | q(p[2])]
    }
}

/// `flight.gif`: every 2nd step a frame with the reference path, the trail of the last 150
/// positions, the best rollouts (cut at the plot's border), the vehicle to scale with its
/// arms and rotors, the obstacles, and time, error and min cost above the plot; equal
/// scales and a legend below. `snapshots` are those taken at the frames' steps; `progress`
/// gets the number of frames encoded so far.
///
/// Frames are quantised to a fixed palette and store only the pixels that changed since
/// the frame before (the rest transparent), which keeps a 20 s flight well under 4 MB.
pub fn flight_gif(
    target: &Path,
    records: &[StepRecord],
    snapshots: &[(usize, BatchSnapshot)],
    reference: &Reference,
    obstacles: &[ObstacleConfig],
    mut progress: impl FnMut(usize),
) -> Result<(), String> {
    register_font();
    let (w, h) = GIF_SIZE;
    let palette = Palette::new();
    super::atomic::write_via_temporary(target, |tmp| {
        let file = std::io::BufWriter::new(std::fs::File::create(tmp).map_err(err)?);
        let mut encoder = gif::Encoder::new(file, w as u16, h as u16, &palette.rgb).map_err(err)?;
        encoder.set_repeat(gif::Repeat::Infinite).map_err(err)?;
        let refs = one_loop(
            &reference
                .samples()
                .iter()
                .map(|s| (s.p.x, s.p.y))
                .collect::<Vec<_>>(),
        );
        let x = range(
            refs.iter()
                .map(|p| p.0)
                .chain(records.iter().map(|r| r.state.p.x)),
        );
        let y = range(
            refs.iter()
                .map(|p| p.1)
                .chain(records.iter().map(|r| r.state.p.y)),
        );
        let (x, y) = (
            (x.start - 0.5)..(x.end + 0.5),
            (y.start - 0.5)..(y.end + 0.5),
        );
        let n = snapshots
            .first()
            .map_or(TOP_ROLLOUTS, |(_, s)| s.best.len());
        let mut keys = vec![
            KeyEntry::new(KeyMark::Line(RGBColor(170, 170, 170), 2), "reference"),
            KeyEntry::new(KeyMark::Line(COLORS[4], 2), "trail"),
            KeyEntry::new(KeyMark::Cross(BLACK), "vehicle (to scale)"),
        ];
        keys.extend(snapshot_keys(n));
        if !obstacles.is_empty() {
            keys.push(KeyEntry::new(KeyMark::Line(RED, 2), "obstacles"));
        }
        let key_h = key_height(&keys, 12, w);
        let mut previous: Option<Vec<u8>> = None;
        let mut buffer = vec![0u8; (w * h * 3) as usize];
        let mut snaps = snapshots.iter().peekable();
        for (frame, (i, r)) in records
            .iter()
            .enumerate()
            .step_by(STEPS_PER_FRAME)
            .enumerate()
        {
            {
                let root = BitMapBackend::with_buffer(&mut buffer, GIF_SIZE).into_drawing_area();
                root.fill(&WHITE).map_err(err)?;
                let (top, rest) = root.split_vertically(48);
                let (plot, key) = rest.split_vertically(h - 48 - key_h);
                top.draw(&Text::new(
                    "quadmppi: MPPI flight, top view",
                    (12, 4),
                    sans(18),
                ))
                .map_err(err)?;
                top.draw(&Text::new(
                    format!(
                        "t = {:6.2} s   error = {:.3} m   min cost = {:.1}",
                        r.t, r.position_error_m, r.stats.min_cost
                    ),
                    (12, 26),
                    sans(14),
                ))
                .map_err(err)?;
                draw_key(&key, &keys, 12, false)?;
                let mut chart = chart_on(&plot, x.clone(), y.clone(), (30, 40), true)?;
                mesh(&mut chart, ("x (m)", "y (m)"), 12)?;
                draw_clipped(&mut chart, &refs, RGBColor(170, 170, 170).stroke_width(2))?;
                draw_obstacles(&mut chart, obstacles, r.t, false)?;
                while snaps.peek().is_some_and(|(s, _)| *s < r.step) {
                    snaps.next();
                }
                if let Some((_, snap)) = snaps.peek().filter(|(s, _)| *s == r.step) {
                    draw_snapshot(&mut chart, snap)?;
                }
                let trail: Vec<(f64, f64)> = records[i.saturating_sub(TRAIL)..=i]
                    .iter()
                    .map(|t| (t.state.p.x, t.state.p.y))
                    .collect();
                draw_clipped(&mut chart, &trail, COLORS[4].stroke_width(2))?;
                // To scale: arms from the centre to the rotors, a disc at each rotor.
                let px_per_m = chart.plotting_area().dim_in_pixel().0 as f64
                    / (chart.x_range().end - chart.x_range().start);
                let rotor_px = ((ROTOR_RADIUS_M * px_per_m).round() as i32).max(2);
                for seg in arms(r) {
                    chart
                        .draw_series(LineSeries::new(seg.to_vec(), BLACK.stroke_width(2)))
                        .map_err(err)?;
                    chart
                        .draw_series(
                            seg.iter()
                                .map(|&p| Circle::new(p, rotor_px, BLACK.stroke_width(1))),
                        )
                        .map_err(err)?;
                }
                root.present().map_err(err)?;
            }
            let indices: Vec<u8> = buffer.chunks_exact(3).map(|p| palette.index(p)).collect();
            let frame_out = gif_frame(&indices, previous.as_deref(), w, h);
            encoder.write_frame(&frame_out).map_err(err)?;
            previous = Some(indices);
            progress(frame + 1);
        }
        encoder.into_inner().map_err(err)?;
        Ok(())
    })
}

/// One GIF frame of palette `indices`, holding only the box of pixels that differ from
/// `previous` (the rest transparent), drawn over the frame before it.
fn gif_frame(indices: &[u8], previous: Option<&[u8]>, w: u32, h: u32) -> gif::Frame<'static> {
    let (w, h) = (w as usize, h as usize);
    let changed = |k: usize| previous.is_none_or(|p| p[k] != indices[k]);
    let (mut x0, mut y0, mut x1, mut y1) = (w, h, 0, 0);
    for y in 0..h {
        for x in 0..w {
            if changed(y * w + x) {
                x0 = x0.min(x);
                x1 = x1.max(x + 1);
                y0 = y0.min(y);
                y1 = y1.max(y + 1);
            }
        }
    }
    if x0 >= x1 {
        // Nothing changed: one transparent pixel keeps the frame (and its delay).
        (x0, y0, x1, y1) = (0, 0, 1, 1);
    }
    let mut buffer = Vec::with_capacity((x1 - x0) * (y1 - y0));
    for y in y0..y1 {
        for x in x0..x1 {
            let k = y * w + x;
            buffer.push(if changed(k) { indices[k] } else { TRANSPARENT });
        }
    }
    gif::Frame {
        delay: (STEPS_PER_FRAME * 5) as u16, // hundredths of a second: 0.05 s per step
        dispose: gif::DisposalMethod::Keep,
        transparent: Some(TRANSPARENT),
        left: x0 as u16,
        top: y0 as u16,
        width: (x1 - x0) as u16,
        height: (y1 - y0) as u16,
        buffer: std::borrow::Cow::Owned(buffer),
        ..gif::Frame::default()
    }
}

/// Number of frames `flight_gif` draws for `steps` records.
pub fn gif_frames(steps: usize) -> usize {
    steps.div_ceil(STEPS_PER_FRAME)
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

/// One vehicle of a fleet picture: its flown path and its reference, from above.
#[derive(Clone, Debug, Default)]
pub struct FleetTrack {
    /// Positions flown (x, y), m.
    pub flown: Vec<(f64, f64)>,
    /// The reference over the same time (x, y), m.
    pub reference: Vec<(f64, f64)>,
    /// True when the flight diverged; its last position is marked with a cross.
    pub diverged: bool,
    /// The vehicle's obstacles (its own course, shifted with its path), drawn where they
    /// stand at t = 0 in a light shade of the vehicle's colour.
    pub obstacles: Vec<ObstacleConfig>,
}

/// Every vehicle of a fleet from above (`fleet.png`): each flown path in its own colour
/// over its dashed reference and its obstacles (a light shade of the same colour), equal
/// metres per pixel, and a cross where a flight diverged.
pub fn fleet_paths(target: &Path, title: &str, tracks: &[FleetTrack]) -> Result<(), String> {
    /// `c` mixed with white: `amount` of the colour, the rest white (0.3 is a light shade).
    fn lighter(c: RGBColor, amount: f64) -> RGBColor {
        let mix = |v: u8| (255.0 - (255.0 - v as f64) * amount).round() as u8;
        RGBColor(mix(c.0), mix(c.1), mix(c.2))
    }
    let (w, h) = FIGURE_SIZE;
    render_png(target, FIGURE_SIZE, |root| {
        let mut keys = vec![
            KeyEntry::new(
                KeyMark::Ramp(COLORS.to_vec()),
                "flown, one colour per vehicle",
            ),
            key_of("reference", BLACK, true),
        ];
        if tracks.iter().any(|t| !t.obstacles.is_empty()) {
            keys.push(KeyEntry::new(
                KeyMark::Ramp(COLORS.iter().map(|&c| lighter(c, 0.3)).collect()),
                "obstacles (at t = 0 s), each vehicle's in its colour",
            ));
        }
        if tracks.iter().any(|t| t.diverged) {
            keys.push(KeyEntry::new(
                KeyMark::Cross(RED),
                "where a flight diverged",
            ));
        }
        let (view, key) = root.split_vertically(h - key_height(&keys, 16, w));
        draw_key(&key, &keys, 16, false)?;
        let area = titled(&view, title, 20)?;
        let refs: Vec<Vec<(f64, f64)>> = tracks.iter().map(|t| one_loop(&t.reference)).collect();
        let outlines: Vec<Vec<Vec<(f64, f64)>>> = tracks
            .iter()
            .map(|t| {
                t.obstacles
                    .iter()
                    .map(|o| obstacle_outline(o, 0.0, false))
                    .collect()
            })
            .collect();
        let all = || {
            tracks
                .iter()
                .flat_map(|t| t.flown.iter())
                .chain(refs.iter().flatten())
                .chain(outlines.iter().flatten().flatten())
        };
        let mut chart = chart_on(
            &area,
            range(all().map(|p| p.0)),
            range(all().map(|p| p.1)),
            (35, 60),
            true,
        )?;
        mesh(&mut chart, ("x (m)", "y (m)"), 14)?;
        let (x, y) = (chart.x_range(), chart.y_range());
        // Under the paths: a light fill and a lighter outline, so overlapping courses of
        // neighbouring vehicles stay apart by colour and the paths read on top.
        for (b, vehicle) in outlines.iter().enumerate() {
            let colour = COLORS[b % COLORS.len()];
            for outline in vehicle {
                let fill = clip_polygon(outline, &x, &y);
                if fill.len() > 2 {
                    chart
                        .draw_series(std::iter::once(Polygon::new(
                            fill,
                            lighter(colour, 0.3).filled(),
                        )))
                        .map_err(err)?;
                }
                draw_clipped(&mut chart, outline, lighter(colour, 0.7).stroke_width(1))?;
            }
        }
        for r in &refs {
            draw_line(&mut chart, BLACK, true, r)?;
        }
        for (b, t) in tracks.iter().enumerate() {
            for part in clip_polyline(&t.flown, &x, &y) {
                draw_line(&mut chart, COLORS[b % COLORS.len()], false, &part)?;
            }
            if let (true, Some(&(px, py))) = (t.diverged, t.flown.last()) {
                let d = 0.01 * (x.end - x.start);
                for (dx, dy) in [(d, d), (d, -d)] {
                    chart
                        .draw_series(std::iter::once(PathElement::new(
                            vec![(px - dx, py - dy), (px + dx, py + dy)],
                            RED.stroke_width(3),
                        )))
                        .map_err(err)?;
                }
            }
        }
        // Last, over every line: each vehicle's number at its path's centre, so that a row
        // of fleet.csv can be found.
        for (b, r) in refs.iter().enumerate().filter(|(_, r)| !r.is_empty()) {
            let n = r.len() as f64;
            let c = r
                .iter()
                .fold((0.0, 0.0), |a, p| (a.0 + p.0 / n, a.1 + p.1 / n));
            if x.contains(&c.0) && y.contains(&c.1) {
                label(&chart, &b.to_string(), c, COLORS[b % COLORS.len()])?;
            }
        }
        Ok(())
    })
}

/// `text` centred on `at`, in a white box framed in `color`, over whatever is drawn there.
fn label(
    chart: &ChartContext<'_, BitMapBackend<'_>, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    text: &str,
    at: (f64, f64),
    color: RGBColor,
) -> Result<(), String> {
    let area = chart.plotting_area();
    let base = area.get_base_pixel();
    let flat = area.strip_coord_spec();
    let (cx, cy) = chart.backend_coord(&at);
    let (cx, cy) = (cx - base.0, cy - base.1);
    use plotters::style::text_anchor::{HPos, Pos, VPos};
    const PX: i32 = 16;
    // plotters puts the baseline PX / 2 below a top-anchored text's anchor; DejaVu's digits
    // are 1493 of its 2384 units of height tall: 10 px at 16 px.
    let digits = (PX * 1493 + 1192) / 2384;
    let font = sans(PX as u32)
        .color(&BLACK)
        .pos(Pos::new(HPos::Center, VPos::Top));
    let (tw, _) = flat.estimate_text_size(text, &font).map_err(err)?;
    let (hw, hh) = (tw as i32 / 2 + 6, digits / 2 + 5);
    let corners = [(cx - hw, cy - hh), (cx + hw, cy + hh)];
    flat.draw(&Rectangle::new(corners, WHITE.filled()))
        .map_err(err)?;
    flat.draw(&Rectangle::new(corners, color.stroke_width(2)))
        .map_err(err)?;
    let top = cy + digits / 2 - PX / 2;
    flat.draw(&Text::new(text.to_string(), (cx, top), font))
        .map_err(err)
}
