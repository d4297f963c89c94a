//! The fleet picture (`fleet.png`): every vehicle's path, reference and obstacles from
//! above.

use super::*;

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
pub(super) fn label(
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
