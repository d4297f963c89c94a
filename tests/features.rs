//! Cargo features: without the defaults the library is a CPU-only controller, and none of
//! the harness, CLI, plotting or GPU crates is in its dependency tree; for a browser the
//! harness draws no OS entropy (getrandom does not build for wasm32 without a JS shim).

use std::process::Command;

/// The crate names in `cargo tree` with `args` (normal and build edges). Not offline: on a
/// new machine the browser target's crates (js-sys, web-sys) are not downloaded yet.
fn tree_names(args: &[&str]) -> Vec<String> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".to_string());
    let out = Command::new(cargo)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(["tree", "--edges", "normal,build", "--prefix", "none"])
        .args(["--format", "{p}"])
        .args(args)
        .output()
        .expect("cargo tree runs");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "cargo tree {args:?} failed: {stderr}");
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter_map(|l| l.split_whitespace().next().map(str::to_string))
        .collect()
}

#[test]
fn the_browser_build_with_the_harness_draws_no_os_entropy() {
    let names = tree_names(&[
        "--target",
        "wasm32-unknown-unknown",
        "--no-default-features",
        "--features",
        "gpu,harness",
    ]);
    assert!(names.iter().any(|n| n == "rand"), "{names:?}");
    assert!(names.iter().any(|n| n == "wgpu"), "{names:?}");
    assert!(
        !names.iter().any(|n| n == "getrandom"),
        "getrandom is in the wasm32 tree: {names:?}"
    );
}

#[test]
fn no_default_features_leaves_out_the_harness_cli_plot_and_gpu_crates() {
    let names = tree_names(&["--no-default-features"]);
    assert!(names.iter().any(|n| n == "quadmppi"), "{names:?}");
    assert!(names.iter().any(|n| n == "nalgebra"), "{names:?}");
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
            !names.iter().any(|n| n == banned),
            "{banned} is in the --no-default-features tree: {names:?}"
        );
    }
}

#[test]
fn the_readmes_commands_need_no_sudo() {
    // A root container has no sudo: a set-up line that starts with it fails there. The
    // README writes commands as root runs them and says to add sudo as a user.
    let readme =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/README.md")).unwrap();
    let mut in_code = false;
    for (i, line) in readme.lines().enumerate() {
        if line.trim_start().starts_with("```") {
            in_code = !in_code;
        } else if in_code {
            assert!(
                !line.trim_start().starts_with("sudo "),
                "README.md:{}: {line}",
                i + 1
            );
        }
    }
}
