//! The flight's pictures, like the paper's visualiser: tracking against time, the path from
//! above and the side, the controls with their limits, the best rollouts of chosen steps,
//! and an animation. Everything is drawn headless with plotters and the bundled font, each
//! file under a temporary name renamed into place.

use super::plot::{register_font, COLORS};
use crate::config::{ModelConfig, ObstacleConfig, ObstacleKind};
use crate::controller::BatchSnapshot;
use crate::reference::Reference;
use crate::sim::StepRecord;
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
/// Arm length for drawing the vehicle (m), from the paper's model.
pub const ARM_LENGTH_M: f64 = 0.15;

type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;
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

fn range(values: impl Iterator<Item = f64>) -> std::ops::Range<f64> {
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

/// One panel of `lines`, each (label, colour, dashed, points); an empty label stays out
/// of the legend.
fn panel(area: &Area, title: &str, axes: (&str, &str), lines: &[Line<'_>]) -> Result<(), String> {
    let t = range(lines.iter().flat_map(|l| l.3.iter().map(|p| p.0)));
    let y = range(lines.iter().flat_map(|l| l.3.iter().map(|p| p.1)));
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 20))
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(60)
        .build_cartesian_2d(t, y)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc(axes.0)
        .y_desc(axes.1)
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(err)?;
    for (label, color, dashed, pts) in lines {
        let style = color.stroke_width(if *dashed { 1 } else { 2 });
        let s = if *dashed {
            chart
                .draw_series(DashedLineSeries::new(pts.iter().copied(), 6, 4, style))
                .map_err(err)?
        } else {
            chart
                .draw_series(LineSeries::new(pts.iter().copied(), style))
                .map_err(err)?
        };
        if !label.is_empty() {
            let c = *color;
            s.label(*label).legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2))
            });
        }
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 13))
        .position(SeriesLabelPosition::UpperRight)
        .draw()
        .map_err(err)
}

/// A panel against time.
fn time_panel(area: &Area, title: &str, y_label: &str, lines: &[Line<'_>]) -> Result<(), String> {
    panel(area, title, ("time (s)", y_label), lines)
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
        (0..=32)
            .map(|k| {
                let a = std::f64::consts::TAU * k as f64 / 32.0;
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

/// `path.png`: the flown path over the reference, from above (x–y) and from the side (x–z),
/// with the obstacles where they stand at t = 0 (red).
pub fn path(
    target: &Path,
    records: &[StepRecord],
    reference: &Reference,
    obstacles: &[ObstacleConfig],
) -> Result<(), String> {
    render_png(target, (1200, 600), |root| {
        let panels = root.split_evenly((1, 2));
        let flown =
            |f: &dyn Fn(&StepRecord) -> (f64, f64)| records.iter().map(f).collect::<Vec<_>>();
        let refp = |f: &dyn Fn(&crate::state::State) -> (f64, f64)| {
            reference
                .samples
                .iter()
                .take(records.len() + 1)
                .map(f)
                .collect::<Vec<_>>()
        };
        panel(
            &panels[0],
            "top view",
            ("x (m)", "y (m)"),
            &[
                vec![
                    (
                        "flown",
                        COLORS[0],
                        false,
                        flown(&|r| (r.state.p.x, r.state.p.y)),
                    ),
                    ("reference", BLACK, false, refp(&|s| (s.p.x, s.p.y))),
                ],
                outlines(obstacles, false),
            ]
            .concat(),
        )?;
        panel(
            &panels[1],
            "side view",
            ("x (m)", "z (m)"),
            &[
                vec![
                    (
                        "flown",
                        COLORS[0],
                        false,
                        flown(&|r| (r.state.p.x, r.state.p.z)),
                    ),
                    ("reference", BLACK, false, refp(&|s| (s.p.x, s.p.z))),
                ],
                outlines(obstacles, true),
            ]
            .concat(),
        )
    })
}

/// The obstacles' outlines at t = 0 as red paths, the first one labelled.
fn outlines(obstacles: &[ObstacleConfig], side: bool) -> Vec<Line<'static>> {
    obstacles
        .iter()
        .enumerate()
        .map(|(i, o)| {
            (
                if i == 0 { "obstacles" } else { "" },
                RED,
                false,
                obstacle_outline(o, 0.0, side),
            )
        })
        .collect()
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

fn draw_snapshot<DB: DrawingBackend>(
    chart: &mut ChartContext<
        '_,
        DB,
        Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
    >,
    snap: &BatchSnapshot,
) -> Result<(), String> {
    let n = snap.best.len();
    for (i, r) in snap.best.iter().enumerate().rev() {
        let pts: Vec<(f64, f64)> = r
            .positions
            .iter()
            .map(|p| (p[0] as f64, p[1] as f64))
            .collect();
        chart
            .draw_series(LineSeries::new(
                pts,
                cost_color(i, n).mix(0.55).stroke_width(1),
            ))
            .map_err(|e| e.to_string())?;
    }
    let reference: Vec<(f64, f64)> = snap
        .reference
        .iter()
        .map(|p| (p[0] as f64, p[1] as f64))
        .collect();
    chart
        .draw_series(LineSeries::new(reference, BLACK.stroke_width(3)))
        .map_err(|e| e.to_string())?;
    let nominal: Vec<(f64, f64)> = snap
        .nominal
        .iter()
        .map(|p| (p[0] as f64, p[1] as f64))
        .collect();
    chart
        .draw_series(LineSeries::new(nominal, COLORS[0].stroke_width(3)))
        .map_err(|e| e.to_string())?;
    Ok(())
}

/// `rollouts.png`: for up to four steps, the best rollouts coloured by cost rank (green
/// best), the nominal's prediction (blue) and the reference slice (black), from above.
pub fn rollouts(
    target: &Path,
    snapshots: &[(usize, BatchSnapshot)],
    records: &[StepRecord],
) -> Result<(), String> {
    let chosen: Vec<&(usize, BatchSnapshot)> = snapshots.iter().take(4).collect();
    render_png(target, FIGURE_SIZE, |root| {
        let panels = root.split_evenly((2, 2));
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
            let t = records.get(*step).map_or(0.0, |r| r.t - 0.05);
            let mut chart = ChartBuilder::on(panel)
                .caption(
                    format!("t = {t:.2} s: best {} of the rollouts", snap.best.len()),
                    ("sans-serif", 18),
                )
                .margin(12)
                .x_label_area_size(30)
                .y_label_area_size(45)
                .build_cartesian_2d(x, y)
                .map_err(err)?;
            chart
                .configure_mesh()
                .x_desc("x (m)")
                .y_desc("y (m)")
                .label_style(("sans-serif", 13))
                .draw()
                .map_err(err)?;
            draw_snapshot(&mut chart, snap)?;
        }
        Ok(())
    })
}

/// The vehicle's two arm segments (X configuration) in world x–y, from its attitude.
fn arms(r: &StepRecord) -> [[(f64, f64); 2]; 2] {
    let q = nalgebra::UnitQuaternion::from_quaternion(r.state.q);
    let c = r.state.p;
    let d = ARM_LENGTH_M * 2.0 * std::f64::consts::FRAC_1_SQRT_2;
    let end = |bx: f64, by: f64| {
        let w = c + q * nalgebra::Vector3::new(bx, by, 0.0);
        (w.x, w.y)
    };
    [[end(d, d), end(-d, -d)], [end(d, -d), end(-d, d)]]
}

/// `flight.gif`: every 2nd step a frame with the reference path, the trail of the last 150
/// positions, the best rollouts, the vehicle with its arms, and time, error and min cost.
/// `snapshots` are those taken at the frames' steps. The vehicle is drawn 4× its size.
pub fn flight_gif(
    target: &Path,
    records: &[StepRecord],
    snapshots: &[(usize, BatchSnapshot)],
    reference: &Reference,
    obstacles: &[ObstacleConfig],
) -> Result<(), String> {
    register_font();
    super::atomic::write_via_temporary(target, |tmp| {
        let delay_ms = (STEPS_PER_FRAME as f64 * 50.0) as u32;
        let root = BitMapBackend::gif(tmp, GIF_SIZE, delay_ms)
            .map_err(err)?
            .into_drawing_area();
        let refs: Vec<(f64, f64)> = reference
            .samples
            .iter()
            .take(reference.samples.len().min(4000))
            .map(|s| (s.p.x, s.p.y))
            .collect();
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
        let mut snaps = snapshots.iter().peekable();
        for (i, r) in records.iter().enumerate().step_by(STEPS_PER_FRAME) {
            root.fill(&WHITE).map_err(err)?;
            let mut chart = ChartBuilder::on(&root)
                .caption("quadmppi: MPPI flight, top view", ("sans-serif", 20))
                .margin(12)
                .x_label_area_size(30)
                .y_label_area_size(40)
                .build_cartesian_2d(x.clone(), y.clone())
                .map_err(err)?;
            chart
                .configure_mesh()
                .x_desc("x (m)")
                .y_desc("y (m)")
                .label_style(("sans-serif", 12))
                .draw()
                .map_err(err)?;
            chart
                .draw_series(LineSeries::new(
                    refs.iter().copied(),
                    RGBColor(200, 200, 200).stroke_width(1),
                ))
                .map_err(err)?;
            while snaps.peek().is_some_and(|(s, _)| *s < r.step) {
                snaps.next();
            }
            let snap = snaps.peek().filter(|(s, _)| *s == r.step).map(|(_, s)| s);
            if let Some(snap) = snap {
                draw_snapshot(&mut chart, snap)?;
            }
            for o in obstacles {
                chart
                    .draw_series(LineSeries::new(
                        obstacle_outline(o, r.t, false),
                        RED.stroke_width(2),
                    ))
                    .map_err(err)?;
            }
            let trail: Vec<(f64, f64)> = records[i.saturating_sub(TRAIL)..=i]
                .iter()
                .map(|t| (t.state.p.x, t.state.p.y))
                .collect();
            chart
                .draw_series(LineSeries::new(trail, COLORS[4].stroke_width(2)))
                .map_err(err)?;
            // Drawn 4× its size: a 0.3 m vehicle is a few pixels at this scale.
            let c = (r.state.p.x, r.state.p.y);
            for seg in arms(r) {
                let seg: Vec<(f64, f64)> = seg
                    .iter()
                    .map(|&(px, py)| (c.0 + 4.0 * (px - c.0), c.1 + 4.0 * (py - c.1)))
                    .collect();
                chart
                    .draw_series(LineSeries::new(seg, BLACK.stroke_width(3)))
                    .map_err(err)?;
            }
            chart
                .draw_series(std::iter::once(Circle::new(
                    (r.state.p.x, r.state.p.y),
                    4,
                    RED.filled(),
                )))
                .map_err(err)?;
            root.draw(&Text::new(
                format!(
                    "t = {:6.2} s   error = {:.3} m   min cost = {:.1}",
                    r.t, r.position_error_m, r.stats.min_cost
                ),
                (60, 40),
                ("sans-serif", 16),
            ))
            .map_err(err)?;
            root.present().map_err(err)?;
        }
        Ok(())
    })
}

/// Number of frames `flight_gif` draws for `steps` records.
pub fn gif_frames(steps: usize) -> usize {
    steps.div_ceil(STEPS_PER_FRAME)
}
