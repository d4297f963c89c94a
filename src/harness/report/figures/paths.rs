//! The top and side views: the flown path against its reference, obstacles, and the best
//! rollouts of one step.

use super::*;

/// Outline of an obstacle at time `t`: from above (x–y), or from the side (x–z) with `side`.
pub(super) fn obstacle_outline(o: &ObstacleConfig, t: f64, side: bool) -> Vec<(f64, f64)> {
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
pub(super) fn draw_obstacles(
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
pub(super) fn obstacle_key() -> KeyEntry {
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
/// first loop's and the dashed line would read as solid. The loop closes where the path
/// comes back to its first point heading to its second: a figure-8 passes its first point
/// halfway round too, at its crossing, in another direction.
pub fn one_loop(points: &[(f64, f64)]) -> Vec<(f64, f64)> {
    let Some(&start) = points.first() else {
        return Vec::new();
    };
    let d = |a: (f64, f64), b: (f64, f64)| (a.0 - b.0).hypot(a.1 - b.1);
    let second = points.get(1).copied().unwrap_or(start);
    let mut kept = vec![start];
    let mut left = false;
    for (i, &p) in points.iter().enumerate().skip(1) {
        left |= d(p, start) > 0.1;
        let next = points.get(i + 1).copied();
        if left && d(p, start) < 1e-6 && next.is_some_and(|n| d(n, second) < 1e-6) {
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
pub(super) fn cost_color(i: usize, n: usize) -> RGBColor {
    let f = if n > 1 {
        i as f64 / (n - 1) as f64
    } else {
        0.0
    };
    RGBColor((40.0 + 200.0 * f) as u8, (180.0 - 140.0 * f) as u8, 60)
}

/// Draws `pts` in `style`, cut to the chart's ranges by [`clip_polyline`], each segment
/// stroked on its own ([`stroke::draw`]).
pub(super) fn draw_clipped(
    chart: &mut ChartContext<'_, BitMapBackend<'_>, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    pts: &[(f64, f64)],
    style: ShapeStyle,
) -> Result<(), String> {
    stroke::draw(chart, pts, style, None, Shape::Path)
}

pub(super) fn draw_snapshot(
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
    draw_clipped(chart, &xy(&snap.nominal), COLORS[0].stroke_width(3))?;
    // The knots: where each horizon step ends, so a schedule whose steps grow shows as
    // dots spreading along the prediction.
    chart
        .draw_series(
            xy(&snap.nominal)
                .into_iter()
                .map(|p| Circle::new(p, 3, COLORS[0].filled())),
        )
        .map_err(|e| e.to_string())?;
    Ok(())
}

/// `from–to s` of a snapshot's horizon steps: one length when they are equal.
fn step_lengths_label(snap: &BatchSnapshot) -> String {
    let mut start = 0.0f32;
    let (mut lo, mut hi) = (f32::INFINITY, 0.0f32);
    for &end in &snap.knot_times_s {
        let h = end - start;
        lo = lo.min(h);
        hi = hi.max(h);
        start = end;
    }
    if hi - lo <= 1e-4 {
        format!("{} steps of {lo:.3} s", snap.knot_times_s.len())
    } else {
        format!("{} steps of {lo:.3}–{hi:.3} s", snap.knot_times_s.len())
    }
}

/// The legend entries of a snapshot: rank colours, nominal, reference slice.
pub(super) fn snapshot_keys(n: usize) -> Vec<KeyEntry> {
    vec![
        KeyEntry::new(
            KeyMark::Ramp((0..n.max(2)).map(|i| cost_color(i, n.max(2))).collect()),
            format!("best {n} rollouts, best (green) to worst (red)"),
        ),
        KeyEntry::new(
            KeyMark::LineDot(COLORS[0]),
            "nominal prediction, a dot per step",
        ),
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
            // The snapshot is taken before the step: the record's time less one control
            // period (the first horizon step's length).
            let period = snap.knot_times_s.first().copied().unwrap_or(0.05) as f64;
            let t = records
                .iter()
                .find(|r| r.step == *step)
                .map_or(0.0, |r| r.t - period);
            let area = titled(
                panel,
                &format!(
                    "t = {t:.2} s: best {} rollouts, {}",
                    snap.best.len(),
                    step_lengths_label(snap)
                ),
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
