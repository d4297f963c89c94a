//! The flight animation (`flight.gif`): the vehicle, its trail and its rollouts, frame by
//! frame.

use super::*;

/// The vehicle's two arm segments (X configuration) in world x–y, from its attitude, each
/// rotor [`ARM_LENGTH_M`] from the centre.
pub(super) fn arms(r: &StepRecord) -> [[(f64, f64); 2]; 2] {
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
pub(super) struct Palette {
    rgb: Vec<u8>,
    lookup: Vec<u8>,
}

/// The palette index GIF frames use for "unchanged since the last frame".
pub(super) const TRANSPARENT: u8 = 255;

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
    crate::harness::report::atomic::write_via_temporary(target, |tmp| {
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
pub(super) fn gif_frame(
    indices: &[u8],
    previous: Option<&[u8]>,
    w: u32,
    h: u32,
) -> gif::Frame<'static> {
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
