//! The command line: bad input gives one clear line and exit code 2; good input gives the
//! documented JSON and files.

mod common;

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
        "'--lambda <L|auto>': must be a positive finite number or \"auto\" (got 0)",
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
    assert_eq!(header.len(), 41);
    assert_eq!(header[0], "step");
    assert_eq!(&header[38..41], ["lambda", "recovered", "control_ms"]);
    let rows: Vec<&str> = lines.collect();
    assert_eq!(rows.len(), 120);
    assert!(rows.iter().all(|r| r.split(',').count() == 41));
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
fn readable_summary_names_the_backend() {
    let out = quadmppi(&["fly", "--duration", "1", "--samples", "32"]);
    assert!(out.status.success());
    let stdout = String::from_utf8(out.stdout).unwrap();
    assert!(stdout.contains("position error    RMS"), "{stdout}");
    assert!(stdout.contains("backend           cpu"), "{stdout}");
}

#[test]
fn adapters_lists_every_adapter_and_explains_auto() {
    let out = quadmppi(&["adapters", "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let adapters = v["adapters"].as_array().unwrap();
    for a in adapters {
        for key in [
            "name",
            "backend",
            "device_type",
            "driver",
            "driver_info",
            "max_storage_buffer_binding_size",
        ] {
            assert!(a.get(key).is_some(), "adapter lacks {key}: {a}");
        }
    }
    let any_hardware = adapters.iter().any(|a| {
        matches!(
            a["device_type"].as_str(),
            Some("DiscreteGpu" | "IntegratedGpu" | "VirtualGpu")
        )
    });
    assert_eq!(
        v["auto"]["backend"],
        if any_hardware { "gpu" } else { "cpu" },
        "{v}"
    );
    assert!(v["auto"]["reason"].as_str().unwrap().len() > 10);
    let text = quadmppi(&["adapters"]);
    let stdout = String::from_utf8(text.stdout).unwrap();
    assert!(stdout.contains("--backend auto picks"), "{stdout}");
    if std::env::var("QUADMPPI_REQUIRE_GPU").as_deref() == Ok("1") {
        assert!(
            !adapters.is_empty(),
            "QUADMPPI_REQUIRE_GPU=1 but no adapter is listed"
        );
    }
}

#[test]
fn fly_on_the_gpu_backend_reports_the_adapter_or_fails_clearly() {
    let out = quadmppi(&[
        "fly",
        "--backend",
        "gpu",
        "--duration",
        "1",
        "--samples",
        "256",
        "--json",
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    if out.status.success() {
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(v["backend"], "gpu");
        assert!(!v["adapter"].as_str().unwrap().is_empty());
        assert_eq!(v["steps"], 20);
    } else {
        assert!(
            std::env::var("QUADMPPI_REQUIRE_GPU").as_deref() != Ok("1"),
            "no GPU under QUADMPPI_REQUIRE_GPU=1: {stderr}"
        );
        assert_eq!(out.status.code(), Some(2));
        assert!(
            stderr.starts_with("error: --backend: no GPU backend: "),
            "{stderr}"
        );
        eprintln!("!!!!!!!! GPU CLI TEST SKIPPED: {stderr}");
    }
}

#[test]
fn bench_json_has_one_object_per_backend_and_k() {
    let out = quadmppi(&[
        "bench",
        "--backend",
        "cpu",
        "--samples",
        "64,128",
        "--iters",
        "3",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let rows = v.as_array().unwrap();
    assert_eq!(rows.len(), 2);
    for (row, k) in rows.iter().zip([64, 128]) {
        for key in [
            "backend",
            "adapter",
            "device_type",
            "samples",
            "horizon",
            "iters",
            "ms_per_iter_median",
            "ms_per_iter_p90",
            "sample_steps_per_s",
        ] {
            assert!(row.get(key).is_some(), "missing {key}: {row}");
        }
        assert_eq!(row["backend"], "cpu");
        assert_eq!(row["samples"], k);
        assert_eq!(row["iters"], 3);
        assert!(row["sample_steps_per_s"].as_f64().unwrap() > 0.0);
    }
    assert_bad_input(
        &["bench", "--samples", "64,0"],
        "error: invalid value '0' for '--samples <LIST>'",
    );
    assert_bad_input(
        &["bench", "--iters", "0"],
        "error: invalid value '0' for '--iters <N>'",
    );
}

#[test]
fn bench_writes_csv_and_a_throughput_plot() {
    let dir = temp_dir("bench-files");
    std::fs::create_dir_all(&dir).unwrap();
    let csv = dir.join("bench.csv");
    let png = dir.join("bench.png");
    let out = quadmppi(&[
        "bench",
        "--backend",
        "cpu",
        "--with-scalar",
        "--samples",
        "64,256",
        "--iters",
        "2",
        "--quiet",
        "--csv",
        csv.to_str().unwrap(),
        "--plot",
        png.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8(out.stdout).unwrap();
    assert!(stdout.contains("lanes/scalar"), "ratios missing: {stdout}");
    let text = std::fs::read_to_string(&csv).unwrap();
    assert_eq!(text.lines().count(), 5, "header + 2 K × 2 paths: {text}");
    assert!(text
        .lines()
        .next()
        .unwrap()
        .starts_with("backend,path,adapter,device_type,samples"));
    common::assert_image(&png, (1000, 640), 50.0);
    assert_bad_input(
        &["bench", "--plot", "/tmp/x.jpg"],
        "error: --plot /tmp/x.jpg: must end in .png",
    );
    assert_bad_input(
        &["bench", "--csv", "/nonexistent-dir/b.csv"],
        "error: --csv /nonexistent-dir/b.csv: directory /nonexistent-dir does not exist",
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn sweep_flies_each_k_and_writes_table_json_and_plot() {
    let dir = temp_dir("sweep");
    let out = quadmppi(&[
        "sweep",
        "--samples",
        "64,256",
        "--duration",
        "6",
        "--backend",
        "cpu",
        "--json",
        "--quiet",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let rows = v.as_array().unwrap();
    assert_eq!(rows.len(), 2);
    assert_eq!(rows[0]["samples"], 64);
    assert_eq!(rows[1]["samples"], 256);
    for r in rows {
        assert_eq!(r["steps"], 120);
        assert!(r["rms_position_error_after_first_loop_m"].as_f64().unwrap() < 2.0);
        assert!(r["mean_effective_sample_size"].as_f64().unwrap() >= 1.0);
    }
    assert!(std::fs::read_to_string(dir.join("sweep.md"))
        .unwrap()
        .contains("| 256 |"));
    common::assert_image(&dir.join("sweep.png"), (1000, 640), 50.0);
    assert_bad_input(
        &["sweep", "--samples", "0"],
        "error: invalid value '0' for '--samples <LIST>'",
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn ctrl_c_stops_the_flight_and_leaves_no_file() {
    let dir = temp_dir("interrupted");
    let child = Command::new(env!("CARGO_BIN_EXE_quadmppi"))
        .args([
            "fly",
            "--duration",
            "3600",
            "--backend",
            "cpu",
            "-q",
            "--out",
            dir.to_str().unwrap(),
        ])
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Let it start flying (the CSV log is being written by then).
    std::thread::sleep(std::time::Duration::from_millis(1500));
    let status = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(130), "{stderr}");
    assert_eq!(
        stderr.trim_end(),
        "error: interrupted; no output was written"
    );
    let left: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(left.is_empty(), "files left after Ctrl-C: {left:?}");
    std::fs::remove_dir_all(&dir).unwrap();
}
