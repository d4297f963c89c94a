//! The command line: bad input gives one clear line and exit code 2; good input gives the
//! documented JSON and files.

use std::path::PathBuf;
use std::process::{Command, Output};

fn quadmppi(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_quadmppi"))
        .args(args)
        .output()
        .expect("binary runs")
}

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("quadmppi-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// Asserts exit code 2, exactly one stderr line containing `expected`, no panic, no stdout.
fn assert_bad_input(args: &[&str], expected: &str) {
    let out = quadmppi(args);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(
        out.status.code(),
        Some(2),
        "{args:?}: exit code; stderr: {stderr}"
    );
    assert!(!stderr.contains("panicked"), "{args:?} panicked: {stderr}");
    assert_eq!(
        stderr.trim_end().lines().count(),
        1,
        "{args:?}: want one line, got: {stderr}"
    );
    assert!(
        stderr.contains(expected),
        "{args:?}: stderr {stderr:?} lacks {expected:?}"
    );
    assert!(out.stdout.is_empty(), "{args:?}: stdout not empty");
}

#[test]
fn bad_flags_name_the_flag_and_exit_2() {
    assert_bad_input(
        &["fly", "--samples", "0"],
        "error: invalid value '0' for '--samples <K>'",
    );
    assert_bad_input(
        &["fly", "--horizon", "0"],
        "error: invalid value '0' for '--horizon <N>'",
    );
    assert_bad_input(
        &["fly", "--horizon", "257"],
        "error: invalid value '257' for '--horizon <N>'",
    );
    assert_bad_input(
        &["fly", "--duration", "-5"],
        "error: invalid value '-5' for '--duration <S>': must be a positive finite number (got -5)",
    );
    assert_bad_input(
        &["fly", "--duration", "NaN"],
        "error: invalid value 'NaN' for '--duration <S>': must be a positive finite number (got NaN)",
    );
    assert_bad_input(
        &["fly", "--duration", "abc"],
        "'--duration <S>': 'abc' is not a number",
    );
    assert_bad_input(
        &["fly", "--trajectory", "square"],
        "error: invalid value 'square' for '--trajectory <TRAJECTORY>'",
    );
    assert_bad_input(
        &["fly", "--scale", "0"],
        "'--scale <M>': must be a positive finite number (got 0)",
    );
    assert_bad_input(
        &["fly", "--period", "inf"],
        "'--period <S>': must be a positive finite number (got inf)",
    );
    assert_bad_input(
        &["fly", "--altitude", "nan"],
        "'--altitude <M>': must be a finite number (got nan)",
    );
    assert_bad_input(
        &["fly", "--lambda", "0"],
        "'--lambda <L>': must be a positive finite number (got 0)",
    );
    assert_bad_input(
        &["fly", "--seed", "-1"],
        "error: invalid value '-1' for '--seed <N>'",
    );
    assert_bad_input(
        &["fly", "--samples", "-3"],
        "error: invalid value '-3' for '--samples <K>'",
    );
    assert_bad_input(
        &["fly", "--backend", "tpu"],
        "error: invalid value 'tpu' for '--backend <BACKEND>'",
    );
    assert_bad_input(&["fly", "--bogus"], "error: unexpected argument '--bogus'");
    assert_bad_input(
        &["reproduce", "--duration", "0"],
        "'--duration <S>': must be a positive finite number (got 0)",
    );
}

#[test]
fn unwritable_out_is_a_usage_error_and_flies_nothing() {
    let blocker = temp_dir("blocker");
    std::fs::write(&blocker, b"a file, not a directory").unwrap();
    let target = blocker.join("sub");
    let out = quadmppi(&["fly", "--duration", "1", "--out", target.to_str().unwrap()]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.starts_with(&format!(
            "error: --out {}: cannot create directory",
            target.display()
        )),
        "{stderr}"
    );
    assert_eq!(stderr.trim_end().lines().count(), 1);
    std::fs::remove_file(&blocker).unwrap();
}

#[test]
fn fly_json_has_the_documented_keys_and_out_writes_log_and_summary() {
    let dir = temp_dir("fly");
    let out = quadmppi(&[
        "fly",
        "--duration",
        "6",
        "--samples",
        "128",
        "--seed",
        "3",
        "--json",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8(out.stdout).unwrap();
    assert_eq!(
        stdout.trim_end().lines().count(),
        1,
        "exactly one JSON line: {stdout}"
    );
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    for key in [
        "trajectory",
        "backend",
        "samples",
        "horizon",
        "duration_s",
        "steps",
        "rms_position_error_m",
        "max_position_error_m",
        "rms_position_error_after_first_loop_m",
        "max_position_error_after_first_loop_m",
        "mean_speed_kmh",
        "loops_completed",
        "diverged",
        "ms_per_step_median",
        "ms_per_step_p99",
        "seed",
        "adapter",
    ] {
        assert!(v.get(key).is_some(), "missing key {key} in {v}");
    }
    assert_eq!(v["trajectory"], "circle");
    assert_eq!(v["backend"], "cpu");
    assert_eq!(v["samples"], 128);
    assert_eq!(v["horizon"], 20);
    assert_eq!(v["steps"], 120);
    assert_eq!(v["loops_completed"], 1);
    assert_eq!(v["seed"], 3);
    assert_eq!(v["diverged"], false);
    let csv = std::fs::read_to_string(dir.join("flight.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(header.len(), 38);
    assert_eq!(header[0], "step");
    let rows: Vec<&str> = lines.collect();
    assert_eq!(rows.len(), 120);
    assert!(rows.iter().all(|r| r.split(',').count() == 38));
    let file: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(file["rms_position_error_m"], v["rms_position_error_m"]);
    let leftovers: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.'))
        .collect();
    assert!(leftovers.is_empty(), "temporary files left: {leftovers:?}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn readable_summary_and_gpu_not_built_yet() {
    let out = quadmppi(&["fly", "--duration", "1", "--samples", "32"]);
    assert!(out.status.success());
    let stdout = String::from_utf8(out.stdout).unwrap();
    assert!(stdout.contains("position error    RMS"), "{stdout}");
    assert!(stdout.contains("backend           cpu"), "{stdout}");
}
