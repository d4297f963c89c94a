//! The flight's pictures: every file exists, decodes, has its size, is not blank; the
//! animation has one frame per two steps; nothing half-written is left behind.

mod common;

use image::AnimationDecoder;
use std::path::{Path, PathBuf};
use std::process::Command;

fn fly_out(name: &str, extra: &[&str]) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("quadmppi-figures-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let mut args = vec![
        "fly",
        "--backend",
        "cpu",
        "-q",
        "--out",
        dir.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let out = Command::new(env!("CARGO_BIN_EXE_quadmppi"))
        .args(&args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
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
        &[
            "--duration",
            "3",
            "--samples",
            "64",
            "--obstacles",
            post.to_str().unwrap(),
        ],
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
