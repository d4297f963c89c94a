//! Cargo features: without the defaults the library is a CPU-only controller, and none of
//! the harness, CLI, plotting or GPU crates is in its dependency tree.

use std::process::Command;

#[test]
fn no_default_features_leaves_out_the_harness_cli_plot_and_gpu_crates() {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".to_string());
    let out = Command::new(cargo)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args([
            "tree",
            "--offline",
            "--no-default-features",
            "--edges",
            "normal,build",
            "--prefix",
            "none",
            "--format",
            "{p}",
        ])
        .output()
        .expect("cargo tree runs");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "cargo tree failed: {stderr}");
    let tree = String::from_utf8_lossy(&out.stdout);
    let names: Vec<&str> = tree
        .lines()
        .filter_map(|l| l.split_whitespace().next())
        .collect();
    assert!(names.contains(&"quadmppi"), "tree: {tree}");
    assert!(names.contains(&"nalgebra"), "tree: {tree}");
    for banned in [
        "clap",
        "indicatif",
        "ctrlc",
        "plotters",
        "gif",
        "wgpu",
        "naga",
        "pollster",
        "rand",
        "rand_distr",
        "toml",
    ] {
        assert!(
            !names.contains(&banned),
            "{banned} is in the --no-default-features tree:\n{tree}"
        );
    }
}
