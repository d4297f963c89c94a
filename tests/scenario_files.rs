//! Scenario files: the shipped presets equal the built-in ones, flags override files, and
//! every malformed file gives its own one-line error, exit code 2, and writes nothing.

mod common;

use common::{argv_with, quadmppi, run_ok};
use quadmppi::presets::Preset;
use quadmppi::scenario_file::{load, parse, to_toml};
use std::path::{Path, PathBuf};

fn scenarios_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios")
}

#[test]
fn shipped_preset_files_equal_the_built_in_presets() {
    for p in Preset::EVERY {
        let file = scenarios_dir().join(format!("{}.toml", p.name()));
        assert_eq!(load(&file).unwrap(), p.scenario(), "{}", file.display());
        assert_eq!(
            parse(&to_toml(&p.scenario()), "round trip").unwrap(),
            p.scenario()
        );
    }
}

#[test]
fn flags_override_the_file() {
    let file = scenarios_dir().join("figure8.toml");
    let (stdout, _) = run_ok(&argv_with(
        "fly --config {} --samples 64 --duration 2 --seed 9 --backend cpu --json -q",
        &[&file],
    ));
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(v["trajectory"], "figure8");
    assert_eq!(v["samples"], 64);
    assert_eq!(v["steps"], 40);
    assert_eq!(v["seed"], 9);
    assert_eq!(v["backend"], "cpu");
}

#[test]
fn malformed_files_each_give_their_error_and_write_nothing() {
    let cases: &[(&str, &str)] = &[
        ("samplez = 3\n", ":1: unknown top-level key `samplez`; expected one of `name`, `duration_s`, `divergence_threshold_m`, `backend`, `model`, `cost`, `mppi`, `pid`, `observer`, `reference`, `disturbance`, `obstacles`, `limits`"),
        ("[observer]\nenable = true\n", ":2: [observer]: unknown key `enable`; did you mean `enabled`?"),
        ("[mppi]\nsample = 3\n", ":2: [mppi]: unknown key `sample`; did you mean `samples`?"),
        ("[mppi]\nsamples = \"many\"\n", ":2: mppi.samples must be a whole number (got the string \"many\")"),
        ("[mppi]\nsamples = \"500\"\n", ":2: mppi.samples must be a whole number (got the string \"500\")"),
        ("[mppi]\nsamples = -3\n", ":2: mppi.samples must be a whole number, 0 or more (got -3)"),
        ("[mppi]\nlambda = \"small\"\n", ":2: mppi.lambda must be a positive number or \"auto\" (got the string \"small\")"),
        ("[mppi]\nnoise_correlation = 1.0\n", ":2: mppi.noise_correlation must be in [0, 1) (got 1)"),
        ("[mppi]\ness_target = 0.0\n", ":2: mppi.ess_target must be a fraction of K in (0, 1] (got 0)"),
        ("[reference]\nafter_end = \"stop\"\n", ":2: reference.after_end must be `continue` or `hold` (got `stop`)"),
        ("[cost]\nvehicle_radius_m = true\n", ":2: cost.vehicle_radius_m must be a number (got true)"),
        ("[[obstacles]]\nkind = \"sphere\"\nposition_m = [0.0, 0.0, \"up\"]\nradius_m = 1.0\n", ":3: obstacles[0].position_m: each value must be a number (got the string \"up\")"),
        ("model = 3\n", ":1: model must be a table (got 3)"),
        ("name = \"x\"\n[mppi]\nhorizon = 20\nsamples = 0\n", ":4: mppi.samples must be in 1..=67108864 (got 0)"),
        ("[mppi]\nlambda = -1.0\n", ":2: mppi.lambda must be a positive finite number (got -1)"),
        ("[reference]\nshape = \"square\"\n", ":2: reference.shape must be one of `circle`, `figure8`, `tilted-circle`, `line` (got `square`)"),
        ("[mppi\nsamples = 3\n", ":1: invalid table header expected `.`, `]`"),
        ("duration_s = nan\n", ":1: duration_s must be a positive finite number (got NaN)"),
        ("[cost]\nprogress_thresholds_m = [0.2, 0.5]\nprogress_bonuses = [1.0]\n", ":3: cost.progress_bonuses must have one bonus per threshold (1 bonuses, 2 thresholds)"),
        ("[mppi]\nnoise_sigma = [1.0, 2.0, 3.0]\n", ":2: mppi.noise_sigma must hold 4 values (got 3)"),
        ("[mppi]\nweighting = \"softmax\"\n", ":2: mppi.weighting must be `normalized` or `plain` (got `softmax`)"),
        ("[model]\nthrust_min_n = 5.0\nthrust_max_n = 4.0\n", ":3: model.thrust_max_n must exceed model.thrust_min_n (4 <= 5)"),
        ("backend = \"tpu\"\n", ":1: backend must be one of `auto`, `cpu`, `gpu` (got `tpu`; did you mean `cpu`?)"),
        ("[pid]\nintegral_limit = -5.0\n", ":2: pid.integral_limit must be a non-negative finite number (got -5)"),
        ("[disturbance]\nmass_error = -2.0\n", ":2: disturbance.mass_error must be in (-0.9, 10] (got -2)"),
        ("[disturbance]\ndelay_steps = 500\n", ":2: disturbance.delay_steps must be at most 100 (got 500)"),
        ("[observer]\nenabled = true\nmax_accel_m_s2 = -1.0\n", ":3: observer.max_accel_m_s2 must be a positive finite number (got -1)"),
        ("[reference]\nshape = \"sqaure\"\n", ":2: reference.shape must be one of `circle`, `figure8`, `tilted-circle`, `line` (got `sqaure`)"),
        ("[reference]\nshape = \"figure-8\"\n", ":2: reference.shape must be one of `circle`, `figure8`, `tilted-circle`, `line` (got `figure-8`; did you mean `figure8`?)"),
        ("[mppi]\nsampels = 500\n", ":2: [mppi]: unknown key `sampels`; did you mean `samples`?"),
        ("[[obstacles]]\nkind = \"sphere\"\nposition_m = [0.0, 0.0, 4.0]\nradius = 1.0\n", ":4: obstacles[0]: unknown key `radius`; did you mean `radius_m`?"),
        ("[disturbance]\nwindd = 3.0\n", ":2: [disturbance]: unknown key `windd`; did you mean `wind_m_s`?"),
    ];
    let dir = std::env::temp_dir().join(format!("quadmppi-bad-scenarios-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    for (i, (text, expected)) in cases.iter().enumerate() {
        let file = dir.join(format!("bad{i}.toml"));
        std::fs::write(&file, text).unwrap();
        let out_dir = dir.join(format!("out{i}"));
        let out = quadmppi(&argv_with(
            "fly --config {} --out {} -q",
            &[&file, &out_dir],
        ));
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "case {i}: {stderr}");
        assert_eq!(
            stderr.trim_end(),
            format!("error: {}{expected}", file.display()),
            "case {i}"
        );
        assert!(!stderr.contains("panicked"));
        assert!(
            !out_dir.exists(),
            "case {i}: {} was created",
            out_dir.display()
        );
    }
    let missing = dir.join("missing.toml");
    let out = quadmppi(&["fly", "--config", missing.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr)
        .starts_with(&format!("error: {}: cannot read: ", missing.display())));
    std::fs::remove_dir_all(&dir).unwrap();
}
