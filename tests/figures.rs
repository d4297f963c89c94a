//! The flight's pictures: every file exists, decodes, has its size, is not blank; the
//! animation has one frame per two steps; nothing half-written is left behind.

mod common;

use common::{argv_with, run_ok};
use image::AnimationDecoder;
use std::path::{Path, PathBuf};

fn fly_out(name: &str, extra: &[&str]) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("quadmppi-figures-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let mut args = argv_with("fly --backend cpu -q --out {}", &[&dir]);
    args.extend_from_slice(extra);
    run_ok(&args);
    dir
}

fn assert_png(path: &Path, size: (u32, u32)) {
    common::assert_image(path, size, 100.0);
}

fn gif_frames(path: &Path) -> Vec<image::RgbaImage> {
    let file = std::io::BufReader::new(std::fs::File::open(path).unwrap());
    let decoder = image::codecs::gif::GifDecoder::new(file).unwrap();
    decoder
        .into_frames()
        .map(|f| f.unwrap().into_buffer())
        .collect()
}

fn no_temporaries(dir: &Path) {
    let hidden: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.'))
        .collect();
    assert!(hidden.is_empty(), "temporary files left: {hidden:?}");
}

#[test]
fn a_short_flight_writes_every_figure_and_the_animation() {
    let dir = fly_out("short", &["--duration", "10"]);
    assert_png(&dir.join("tracking.png"), (1200, 900));
    assert_png(&dir.join("controls.png"), (1200, 900));
    assert_png(&dir.join("rollouts.png"), (1200, 900));
    assert_png(&dir.join("path.png"), (1200, 600));
    let frames = gif_frames(&dir.join("flight.gif"));
    assert_eq!(frames.len(), 100, "200 steps, a frame every 2nd");
    for (i, f) in frames.iter().enumerate().step_by(33) {
        assert_eq!(f.dimensions(), (640, 640));
        let rgb = image::DynamicImage::ImageRgba8(f.clone()).to_rgb8();
        assert!(common::luminance_variance(&rgb) > 50.0, "frame {i} blank");
    }
    // Frames differ: the vehicle moves.
    assert_ne!(frames[10].as_raw(), frames[60].as_raw());
    image::DynamicImage::ImageRgba8(frames[60].clone())
        .to_rgb8()
        .save(std::env::temp_dir().join("quadmppi-frame-60.png"))
        .unwrap();
    no_temporaries(&dir);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_long_flight_animates_only_when_asked() {
    let dir = fly_out("long", &["--duration", "21", "--samples", "64"]);
    assert!(dir.join("tracking.png").exists());
    assert!(
        !dir.join("flight.gif").exists(),
        "flights over 20 s animate only with --animate"
    );
    std::fs::remove_dir_all(&dir).unwrap();
    let dir = fly_out(
        "long-animated",
        &["--duration", "21", "--samples", "64", "--animate"],
    );
    assert_eq!(gif_frames(&dir.join("flight.gif")).len(), 210);
    no_temporaries(&dir);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The bounding box (width, height) in pixels of the largest 8-connected group of pixels
/// of exactly `color` with x in `columns`.
fn largest_blob(
    img: &image::RgbImage,
    color: [u8; 3],
    columns: std::ops::Range<u32>,
) -> (u32, u32) {
    let (w, h) = img.dimensions();
    let hit = |x: u32, y: u32| columns.contains(&x) && img.get_pixel(x, y).0 == color;
    let mut seen = vec![false; (w * h) as usize];
    let mut best = (0, 0);
    for sy in 0..h {
        for sx in 0..w {
            if seen[(sy * w + sx) as usize] || !hit(sx, sy) {
                continue;
            }
            let (mut x0, mut x1, mut y0, mut y1) = (sx, sx, sy, sy);
            let mut stack = vec![(sx, sy)];
            seen[(sy * w + sx) as usize] = true;
            while let Some((x, y)) = stack.pop() {
                (x0, x1, y0, y1) = (x0.min(x), x1.max(x), y0.min(y), y1.max(y));
                for dy in -1i64..=1 {
                    for dx in -1i64..=1 {
                        let (nx, ny) = (x as i64 + dx, y as i64 + dy);
                        if nx < 0 || ny < 0 || nx >= w as i64 || ny >= h as i64 {
                            continue;
                        }
                        let (nx, ny) = (nx as u32, ny as u32);
                        if !seen[(ny * w + nx) as usize] && hit(nx, ny) {
                            seen[(ny * w + nx) as usize] = true;
                            stack.push((nx, ny));
                        }
                    }
                }
            }
            let size = (x1 - x0 + 1, y1 - y0 + 1);
            if size.0 * size.1 > best.0 * best.1 {
                best = size;
            }
        }
    }
    best
}

#[test]
fn top_views_have_equal_metres_per_pixel_on_both_axes() {
    // A round post of radius 1 m inside the circle: drawn round, its outline's box is
    // square, whatever the data's extent on each axis.
    let post = std::env::temp_dir().join(format!("quadmppi-post-{}.toml", std::process::id()));
    std::fs::write(
        &post,
        "[[obstacles]]\nkind = \"cylinder\"\nposition_m = [0.0, 0.0, 0.0]\nradius_m = 1.0\nheight_m = 8.0\n",
    )
    .unwrap();
    let dir = fly_out(
        "aspect",
        &argv_with("--duration 3 --samples 64 --obstacles {}", &[&post]),
    );
    let red = [255, 0, 0];
    let path = image::open(dir.join("path.png")).unwrap().to_rgb8();
    let (w, h) = largest_blob(&path, red, 0..600);
    assert!(w > 60, "the post is drawn: {w} × {h} px");
    assert!(w.abs_diff(h) <= 2, "path.png top view: post {w} × {h} px");
    let frame =
        image::DynamicImage::ImageRgba8(gif_frames(&dir.join("flight.gif"))[0].clone()).to_rgb8();
    let (w, h) = largest_blob(&frame, red, 0..640);
    assert!(w > 30, "the post is drawn in the animation: {w} × {h} px");
    assert!(w.abs_diff(h) <= 2, "flight.gif: post {w} × {h} px");
    std::fs::remove_dir_all(&dir).unwrap();
    std::fs::remove_file(&post).unwrap();
}

#[test]
fn a_20_s_animation_stays_under_4_mb() {
    let dir = fly_out("gif-size", &["--duration", "20"]);
    let bytes = std::fs::metadata(dir.join("flight.gif")).unwrap().len();
    assert!(bytes < 4_000_000, "flight.gif is {bytes} bytes");
    let frames = gif_frames(&dir.join("flight.gif"));
    assert_eq!(frames.len(), 200);
    for i in [0, 1, 100, 199] {
        image::DynamicImage::ImageRgba8(frames[i].clone())
            .to_rgb8()
            .save(std::env::temp_dir().join(format!("quadmppi-gif20-frame-{i}.png")))
            .unwrap();
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

const THRUST_BLUE: [u8; 3] = [31, 119, 180];
const LIMIT_RED: [u8; 3] = [200, 0, 0];

/// The rows of the pixels of exactly `color` in `columns` × `rows` of `img`.
fn rows_of(
    img: &image::RgbImage,
    color: [u8; 3],
    columns: std::ops::Range<u32>,
    rows: std::ops::Range<u32>,
) -> Vec<u32> {
    rows.filter(|&y| columns.clone().any(|x| img.get_pixel(x, y).0 == color))
        .collect()
}

/// Asserts that in the thrust panel of controls.png (its top quarter), within `columns`,
/// the thrust line is drawn over the rows of `lo..=hi` N and no further (2 px: the stroke's
/// half width and rounding), the rows placed by the two dashed limit lines (0.3 and 19 N).
fn assert_thrust_drawn_within(
    img: &image::RgbImage,
    columns: std::ops::Range<u32>,
    lo: f64,
    hi: f64,
) {
    let red: Vec<u32> = (0..225)
        .filter(|&y| {
            columns
                .clone()
                .filter(|&x| img.get_pixel(x, y).0 == LIMIT_RED)
                .count()
                > 50
        })
        .collect();
    let centre = |rows: Vec<u32>| rows.iter().sum::<u32>() as f64 / rows.len() as f64;
    let (first, last) = (red[0], *red.last().unwrap());
    let top = centre(red.iter().copied().filter(|&y| y <= first + 3).collect());
    let bottom = centre(red.iter().copied().filter(|&y| y + 3 >= last).collect());
    let row = |v: f64| top + (19.0 - v) / (19.0 - 0.3) * (bottom - top);
    let blue = rows_of(img, THRUST_BLUE, columns.clone(), 0..225);
    let (b0, b1) = (blue[0] as f64, *blue.last().unwrap() as f64);
    assert!(
        b0 >= row(hi) - 2.0 && b1 <= row(lo) + 2.0,
        "columns {columns:?}: thrust drawn over rows {b0}..={b1} (≈ {:.2}..{:.2} N), the data \
         {lo:.2}..{hi:.2} N over rows {:.1}..={:.1}",
        19.0 - (b1 - top) / (bottom - top) * 18.7,
        19.0 - (b0 - top) / (bottom - top) * 18.7,
        row(hi),
        row(lo)
    );
    assert!(
        b0 <= row(hi) + 2.0 && b1 >= row(lo) - 2.0,
        "columns {columns:?}: the extremes are drawn"
    );
}

/// The logged thrust's range in flight.csv.
fn thrust_range(dir: &Path) -> (f64, f64) {
    let csv = std::fs::read_to_string(dir.join("flight.csv")).unwrap();
    let mut lines = csv.lines();
    let col = lines
        .next()
        .unwrap()
        .split(',')
        .position(|c| c == "thrust_n")
        .unwrap();
    lines
        .map(|l| l.split(',').nth(col).unwrap().parse::<f64>().unwrap())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        })
}

#[test]
fn a_flights_thrust_is_drawn_within_its_logged_range() {
    let dir = fly_out("thrust-range", &["--duration", "30"]);
    let (lo, hi) = thrust_range(&dir);
    let img = image::open(dir.join("controls.png")).unwrap().to_rgb8();
    // One panel over the whole flight, left of the legend column.
    assert_thrust_drawn_within(&img, 0..1050, lo, hi);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Records of a synthetic 400 s flight: thrust noise over 10.5–19 N reversing almost
/// every step, rates and position on 5 s loops.
fn long_records() -> Vec<quadmppi::harness::sim::StepRecord> {
    use quadmppi::harness::sim::StepRecord;
    use quadmppi::state::State;
    use rand::{Rng, SeedableRng};
    let mut rng = rand::rngs::StdRng::seed_from_u64(7);
    (0..8000)
        .map(|i| {
            let u: f64 = rng.random();
            let t = 0.05 * (i + 1) as f64;
            let a = std::f64::consts::TAU * t / 5.0;
            let p = nalgebra::Vector3::new(4.0 * a.cos(), 4.0 * a.sin(), 4.0);
            StepRecord {
                step: i,
                t,
                state: State::hover_at(p * 1.02),
                reference: State::hover_at(p),
                control: [10.5 + 8.5 * u, a.sin(), a.cos(), 0.1],
                position_error_m: 0.08 + 0.02 * u,
                stats: Default::default(),
                control_ms: 0.0,
            }
        })
        .collect()
}

#[test]
fn a_long_flights_panels_stay_within_the_data_and_zoom_on_its_last_20_s() {
    use quadmppi::harness::report::figures;
    let dir = std::env::temp_dir().join(format!("quadmppi-figures-{}-zoom", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let records = long_records();
    let (lo, hi) = records
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), r| {
            (a.min(r.control[0]), b.max(r.control[0]))
        });
    figures::controls(&dir.join("controls.png"), &records, &Default::default()).unwrap();
    figures::tracking(&dir.join("tracking.png"), &records).unwrap();
    let img = image::open(dir.join("controls.png")).unwrap().to_rgb8();
    // The whole flight on the left three fifths of the plots, its last 20 s on the right.
    assert_thrust_drawn_within(&img, 0..630, lo, hi);
    assert_thrust_drawn_within(&img, 630..1050, lo, hi);
    let last_20_s: Vec<f64> = records[7600..].iter().map(|r| r.control[0]).collect();
    let (zlo, zhi) = last_20_s
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    assert_thrust_drawn_within(&img, 630..1050, zlo, zhi);
    for name in ["controls.png", "tracking.png"] {
        let img = image::open(dir.join(name)).unwrap().to_rgb8();
        let shaded = |columns: std::ops::Range<u32>| {
            columns
                .flat_map(|x| (0..900).map(move |y| (x, y)))
                .filter(|&(x, y)| {
                    let p = img.get_pixel(x, y).0;
                    p[0] == 255 && (236..=244).contains(&p[1]) && (203..=212).contains(&p[2])
                })
                .count()
        };
        // 20 of 400 s shaded in each whole-flight panel (the plot is about 550 px wide:
        // a band about 25 px wide and 150 high, partly under the lines), and nothing
        // shaded in the zooms.
        assert!(
            shaded(0..630) > 2000,
            "{name}: shaded {} px",
            shaded(0..630)
        );
        assert_eq!(shaded(630..1050), 0, "{name}");
        // The zoom spreads the last 20 s across its plot, about 340 px.
        let drawn: Vec<u32> = (630..1050)
            .filter(|&x| (0..225).any(|y| img.get_pixel(x, y).0 == THRUST_BLUE))
            .collect();
        assert!(
            drawn.last().unwrap() - drawn[0] > 300,
            "{name}: the zoom's line spans columns {}..{}",
            drawn[0],
            drawn.last().unwrap()
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_short_flights_panels_have_no_zoom() {
    let dir = fly_out("no-zoom", &["--duration", "3", "--samples", "64"]);
    let img = image::open(dir.join("tracking.png")).unwrap().to_rgb8();
    let shaded = img
        .pixels()
        .filter(|p| p.0[0] == 255 && (236..=244).contains(&p.0[1]) && (203..=212).contains(&p.0[2]))
        .count();
    assert_eq!(shaded, 0);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Pixels of exactly black inside the top view of path.png (its plot, off the axes).
fn black_in_top_view(dir: &Path) -> usize {
    let img = image::open(dir.join("path.png")).unwrap().to_rgb8();
    (90..580)
        .flat_map(|x| (45..510).map(move |y| (x, y)))
        .filter(|&(x, y)| img.get_pixel(x, y).0 == [0, 0, 0])
        .count()
}

#[test]
fn the_reference_shows_over_a_precise_flights_path() {
    // The precise circle flies within centimetres of its reference: drawn under the flown
    // line, the dashed reference was hidden. On top, about 60 % of its 2 px line shows
    // (8 px dashes, 5 px gaps) around a circle of some 1400 px.
    let dir = fly_out(
        "precise-path",
        &["--trajectory", "precise-circle", "--duration", "10"],
    );
    let black = black_in_top_view(&dir);
    assert!(
        black > 1500,
        "{black} reference pixels show in the top view"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_tall_side_view_has_equal_metres_per_pixel() {
    // The tilted circle climbs 2.4 m over its 8 m: drawn to scale, a ball of radius 1 m
    // at its centre is round in the side view.
    let ball = std::env::temp_dir().join(format!("quadmppi-ball-{}.toml", std::process::id()));
    std::fs::write(
        &ball,
        "[[obstacles]]\nkind = \"sphere\"\nposition_m = [0.0, 0.0, 4.0]\nradius_m = 1.0\n",
    )
    .unwrap();
    let dir = fly_out(
        "side-aspect",
        &argv_with(
            "--trajectory tilted-circle --duration 5 --samples 64 --obstacles {}",
            &[&ball],
        ),
    );
    let path = image::open(dir.join("path.png")).unwrap().to_rgb8();
    let (w, h) = largest_blob(&path, [255, 0, 0], 600..1200);
    assert!(w > 60, "the ball is drawn: {w} × {h} px");
    assert!(w.abs_diff(h) <= 2, "path.png side view: ball {w} × {h} px");
    std::fs::remove_dir_all(&dir).unwrap();
    std::fs::remove_file(&ball).unwrap();
}

#[test]
fn fleet_numbers_sit_on_top_of_every_line() {
    use quadmppi::harness::report::figures::{fleet_paths, FleetTrack};
    let circle = |cx: f64| -> Vec<(f64, f64)> {
        (0..=200)
            .map(|k| {
                let a = std::f64::consts::TAU * k as f64 / 200.0;
                (cx + 2.0 * a.cos(), 2.0 * a.sin())
            })
            .collect()
    };
    // Vehicle 1 flies a straight line through both paths' centres, where the numbers are.
    let line: Vec<(f64, f64)> = (0..=90).map(|k| (-3.0 + 0.1 * k as f64, 0.0)).collect();
    let tracks = [
        FleetTrack {
            flown: circle(0.0),
            reference: circle(0.0),
            diverged: false,
            obstacles: Vec::new(),
        },
        FleetTrack {
            flown: line,
            reference: circle(3.0),
            diverged: false,
            obstacles: Vec::new(),
        },
    ];
    let file =
        std::env::temp_dir().join(format!("quadmppi-fleet-labels-{}.png", std::process::id()));
    fleet_paths(&file, "two vehicles", &tracks).unwrap();
    let img = image::open(&file).unwrap().to_rgb8();
    std::fs::remove_file(&file).unwrap();
    // The red line's row, and the gaps in it.
    let red = [214, 39, 40];
    let count = |y: u32| (0..1200).filter(|&x| img.get_pixel(x, y).0 == red).count();
    let row = (0..900).max_by_key(|&y| count(y)).unwrap();
    let xs: Vec<u32> = (0..1200)
        .filter(|&x| img.get_pixel(x, row).0 == red)
        .collect();
    let gaps: Vec<(u32, u32)> = xs
        .windows(2)
        .filter(|w| w[1] - w[0] > 1)
        .map(|w| (w[0] + 1, w[1]))
        .collect();
    assert_eq!(
        gaps.len(),
        2,
        "the red line is broken by the two numbers' boxes: {gaps:?}"
    );
    for (a, b) in gaps {
        assert!(b - a >= 16, "a box {} px wide", b - a);
        // Inside the box: white around a dark digit.
        let inside: Vec<[u8; 3]> = (a..b)
            .flat_map(|x| (row - 5..=row + 5).map(move |y| (x, y)))
            .map(|(x, y)| img.get_pixel(x, y).0)
            .collect();
        assert!(
            inside
                .iter()
                .any(|p| p[0] < 100 && p[1] < 100 && p[2] < 100),
            "a digit"
        );
        assert!(inside.iter().filter(|p| **p == [255, 255, 255]).count() > inside.len() / 3);
    }
}

/// Distance from `p` to the polyline `line`.
fn distance_to_polyline(p: (f64, f64), line: &[(f64, f64)]) -> f64 {
    line.windows(2)
        .map(|w| {
            let (a, b) = (w[0], w[1]);
            let (dx, dy) = (b.0 - a.0, b.1 - a.1);
            let len2 = dx * dx + dy * dy;
            let t = if len2 > 0.0 {
                (((p.0 - a.0) * dx + (p.1 - a.1) * dy) / len2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            (p.0 - a.0 - t * dx).hypot(p.1 - a.1 - t * dy)
        })
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn every_shipped_shapes_drawn_reference_covers_its_whole_path() {
    // path.png draws one loop of the reference. The figure-8 passes its start at its
    // crossing halfway round; the loop taken there drew the right lobe only.
    use quadmppi::harness::report::figures::one_loop;
    use quadmppi::presets::Preset;
    use quadmppi::reference::Reference;
    for preset in Preset::EVERY {
        let scenario = preset.scenario();
        let reference = Reference::generate(&scenario.reference, 30.0, scenario.model.dt_s);
        for side in [false, true] {
            let points: Vec<(f64, f64)> = reference
                .samples()
                .iter()
                .map(|s| (s.p.x, if side { s.p.z } else { s.p.y }))
                .collect();
            let drawn = one_loop(&points);
            let worst = points
                .iter()
                .map(|&p| distance_to_polyline(p, &drawn))
                .fold(0.0, f64::max);
            assert!(
                worst < 0.02,
                "{} ({} view): a reference point lies {worst:.3} m from the drawn loop",
                preset.name(),
                if side { "side" } else { "top" }
            );
            assert!(
                drawn.len() < points.len() / 2,
                "{}: one loop of 6 is drawn, not all {} points ({})",
                preset.name(),
                points.len(),
                drawn.len()
            );
        }
    }
}

#[test]
fn a_time_panel_of_values_never_below_zero_starts_at_zero() {
    // tracking.png's position error ran its axis down to −0.04 m.
    use quadmppi::harness::report::figures::value_range;
    let error = value_range([0.0, 0.003, 0.02, 0.011].into_iter());
    assert_eq!(error.start, 0.0);
    assert!(error.end > 0.02);
    // A value that crosses zero keeps its padding below.
    let rate = value_range([-0.5, 0.2, 1.0].into_iter());
    assert!(rate.start < -0.5);
    // Far from zero nothing changes.
    let altitude = value_range([3.9, 4.1].into_iter());
    assert!(altitude.start > 3.8 && altitude.start < 3.9);
}
