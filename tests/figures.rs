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
