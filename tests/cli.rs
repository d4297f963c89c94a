//! The command line: bad input gives one clear line and exit code 2; good input gives the
//! documented JSON and files.

mod common;

use common::{argv, argv_with, quadmppi, run, run_ok};
use std::path::PathBuf;
use std::process::Command;

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("quadmppi-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// `temp_dir(name)`, made.
fn made_dir(name: &str) -> PathBuf {
    let d = temp_dir(name);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Writes `contents` to `dir/name` and returns its path.
fn write_file(dir: &std::path::Path, name: &str, contents: impl AsRef<[u8]>) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, contents).unwrap();
    path
}

/// The JSON file at `path`, parsed.
fn read_json(path: &std::path::Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// Runs `args` (which ask for JSON on stdout), asserting exit code 0; returns the parsed
/// stdout and the stderr.
fn run_json(args: &[&str]) -> (serde_json::Value, String) {
    let (stdout, stderr) = run_ok(args);
    let v = serde_json::from_str(&stdout).unwrap_or_else(|e| panic!("{args:?}: {e}: {stdout}"));
    (v, stderr)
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

/// `assert_bad_input` for each (arguments, expected stderr) case.
fn assert_bad_inputs(cases: &[(&[&str], &str)]) {
    for (args, expected) in cases {
        assert_bad_input(args, expected);
    }
}

#[test]
fn bad_flags_name_the_flag_and_exit_2() {
    assert_bad_inputs(&[
        (&["fly", "--samples", "0"], "error: invalid value '0' for '--samples <K>'"),
        (&["fly", "--horizon", "0"], "error: invalid value '0' for '--horizon <N>'"),
        (&["fly", "--horizon", "257"], "error: invalid value '257' for '--horizon <N>'"),
        (&["fly", "--duration", "-5"], "error: invalid value '-5' for '--duration <S>': must be a positive finite number (got -5)"),
        (&["fly", "--duration", "NaN"], "error: invalid value 'NaN' for '--duration <S>': must be a positive finite number (got NaN)"),
        (&["fly", "--duration", "abc"], "'--duration <S>': 'abc' is not a number"),
        (&["fly", "--trajectory", "square"], "error: invalid value 'square' for '--trajectory <TRAJECTORY>'"),
        (&["fly", "--scale", "0"], "'--scale <M>': must be a positive finite number (got 0)"),
        (&["fly", "--period", "inf"], "'--period <S>': must be a positive finite number (got inf)"),
        (&["fly", "--altitude", "nan"], "'--altitude <M>': must be a finite number (got nan)"),
        (&["fly", "--lambda", "0"], "'--lambda <L|auto>': must be a positive finite number or \"auto\" (got 0)"),
        (&["fly", "--samples", "-3"], "error: invalid value '-3' for '--samples <K>'"),
        (&["fly", "--backend", "tpu"], "error: invalid value 'tpu' for '--backend <BACKEND>'"),
        (&["fly", "--bogus"], "error: unexpected argument '--bogus'"),
        (&["reproduce", "--duration", "0"], "'--duration <S>': must be a positive finite number (got 0)"),
        (&["fly", "--model-delay", "-0.1"], "'--model-delay <S>': must be a delay in seconds in [0, 10] (got -0.1)"),
        (&["fly", "--model-delay", "11"], "'--model-delay <S>': must be a delay in seconds in [0, 10] (got 11)"),
        (&["fly", "--iterations", "0"], "error: invalid value '0' for '--iterations <N>'"),
        (&["fly", "--warm-start-iterations", "1001"], "error: invalid value '1001' for '--warm-start-iterations <N>'"),
    ]);
}

#[test]
fn unwritable_out_is_a_usage_error_and_flies_nothing() {
    let blocker = temp_dir("blocker");
    std::fs::write(&blocker, b"a file, not a directory").unwrap();
    let target = blocker.join("sub");
    let out = quadmppi(&["fly", "--duration", "1", "--out", target.to_str().unwrap()]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert_eq!(
        stderr.trim_end(),
        format!(
            "error: --out {}: {} is an existing file, not a directory",
            target.display(),
            blocker.display()
        ),
    );
    assert_eq!(stderr.trim_end().lines().count(), 1);
    std::fs::remove_file(&blocker).unwrap();
}

#[test]
fn fly_json_has_the_documented_keys_and_out_writes_log_and_summary() {
    let dir = temp_dir("fly");
    let out = quadmppi(&argv_with(
        "fly --duration 6 --samples 128 --seed 3 --json --out {}",
        &[&dir],
    ));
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
        "nonfinite_samples",
        "collided_samples",
        "zero_weight_samples",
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
    assert_eq!(header.len(), 46);
    assert_eq!(header[0], "step");
    assert_eq!(&header[35..37], ["nonfinite_samples", "collided_samples"]);
    assert_eq!(&header[39..42], ["lambda", "recovered", "control_ms"]);
    assert_eq!(
        &header[42..46],
        [
            "disturbance_x_m_s2",
            "disturbance_y_m_s2",
            "disturbance_z_m_s2",
            "thrust_efficiency"
        ]
    );
    let rows: Vec<&str> = lines.collect();
    assert_eq!(rows.len(), 120);
    assert!(rows.iter().all(|r| r.split(',').count() == 46));
    let file: serde_json::Value = read_json(&dir.join("summary.json"));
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
    let (v, _) = run_json(&["adapters", "--json"]);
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
    let out = quadmppi(&argv("fly --backend gpu --duration 1 --samples 256 --json"));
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
    let (v, _) = run_json(&argv(
        "bench --backend cpu --samples 64,128 --iters 3 --json",
    ));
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
            "ms_per_iter_p99",
            "ms_per_iter_max",
            "warmup_steps",
            "sample_steps_per_s",
        ] {
            assert!(row.get(key).is_some(), "missing {key}: {row}");
        }
        let ms = |key: &str| row[key].as_f64().unwrap();
        assert!(
            ms("ms_per_iter_median") <= ms("ms_per_iter_p90")
                && ms("ms_per_iter_p90") <= ms("ms_per_iter_p99")
                && ms("ms_per_iter_p99") <= ms("ms_per_iter_max"),
            "{row}"
        );
        // Three timed steps: the 99th percentile is the slowest of them.
        assert_eq!(ms("ms_per_iter_p99"), ms("ms_per_iter_max"));
        let warmup = row["warmup_steps"].as_u64().unwrap();
        assert!((3..=500).contains(&warmup), "{row}");
        assert_eq!(row["backend"], "cpu");
        assert_eq!(row["samples"], k);
        assert_eq!(row["iters"], 3);
        assert!(row["sample_steps_per_s"].as_f64().unwrap() > 0.0);
        assert_eq!(row["trajectory"], "circle");
        assert_eq!(row["passes_per_step"], 1);
    }
    // A precise preset's controller: two passes a step, counted in the throughput.
    let (v, _) = run_json(&argv(
        "bench --backend cpu --samples 64 --iters 3 --trajectory precise-circle --json",
    ));
    let row = &v.as_array().unwrap()[0];
    assert_eq!(row["trajectory"], "precise-circle");
    assert_eq!(row["passes_per_step"], 2);
    let per_s = row["sample_steps_per_s"].as_f64().unwrap();
    let median_s = row["ms_per_iter_median"].as_f64().unwrap() * 1e-3;
    assert!(
        (per_s * median_s / (2.0 * 64.0 * 20.0) - 1.0).abs() < 1e-9,
        "{row}"
    );
    assert_bad_inputs(&[
        (
            &["bench", "--vehicles", "2", "--trajectory", "precise-circle"],
            "error: --trajectory precise-circle with --vehicles 2: a fleet is benchmarked on the circle only",
        ),
        (
            &["bench", "--samples", "64,0"],
            "error: invalid value '0' for '--samples <LIST>'",
        ),
        (
            &["bench", "--iters", "0"],
            "error: invalid value '0' for '--iters <N>'",
        ),
    ]);
}

#[test]
fn bench_writes_csv_and_a_throughput_plot() {
    let dir = made_dir("bench-files");
    let csv = dir.join("bench.csv");
    let png = dir.join("bench.png");
    let out = quadmppi(&argv_with(
        "bench --backend cpu --with-scalar --samples 64,256 --iters 2 --quiet --csv {} --plot {}",
        &[&csv, &png],
    ));
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8(out.stdout).unwrap();
    assert!(stdout.contains("lanes/scalar"), "ratios missing: {stdout}");
    // The table shows the tail and says how it warmed up, as the JSON and CSV carry it.
    assert!(
        stdout.contains("| median ms | p90 ms | p99 ms | max ms |"),
        "{stdout}"
    );
    assert!(
        stdout.contains("2 timed steps a row of the circle controller, after ")
            && stdout.contains(" untimed warm-up steps (at least 3 and 0.5 s, at most 500)"),
        "{stdout}"
    );
    let text = std::fs::read_to_string(&csv).unwrap();
    assert_eq!(text.lines().count(), 5, "header + 2 K × 2 paths: {text}");
    let header = text.lines().next().unwrap();
    assert!(header.starts_with("backend,path,adapter,device_type,samples"));
    assert!(header
        .ends_with(",ms_per_iter_p99,ms_per_iter_max,warmup_steps,trajectory,passes_per_step"));
    common::assert_image(&png, (1000, 640), 50.0);
    assert_bad_inputs(&[
        (
            &["bench", "--plot", "/tmp/x.jpg"],
            "error: --plot /tmp/x.jpg: must end in .png",
        ),
        (
            &["bench", "--csv", "/nonexistent-dir/b.csv"],
            "error: --csv /nonexistent-dir/b.csv: directory /nonexistent-dir does not exist",
        ),
    ]);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn sweep_flies_each_k_and_writes_table_json_and_plot() {
    let dir = temp_dir("sweep");
    let (v, _) = run_json(&argv_with(
        "sweep --samples 64,256 --duration 6 --backend cpu --json --quiet --out {}",
        &[&dir],
    ));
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
fn ctrl_c_writes_what_was_flown_and_exits_130() {
    let dir = temp_dir("interrupted");
    // An hour's flight (72000 steps: its pictures keep every 4th step) that Ctrl-C cuts short.
    let child = Command::new(env!("CARGO_BIN_EXE_quadmppi"))
        .args(argv_with(
            "fly --duration 3600 --backend cpu -q --json --out {}",
            &[&dir],
        ))
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Until the log has rows on disk (its buffer flushes every 8 KiB, some 15 steps).
    let partial = dir.join(".flight.csv.partial");
    let started = std::time::Instant::now();
    while std::fs::metadata(&partial).map_or(0, |m| m.len()) < 8192 {
        assert!(started.elapsed().as_secs() < 120, "no steps logged");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let status = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(130), "{stderr}");
    let last = stderr.trim_end().lines().last().unwrap();
    assert!(
        last.starts_with("error: interrupted at ")
            && last.ends_with(" s of 3600 s; the files hold what was flown"),
        "{stderr}"
    );
    let mut left: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    left.sort();
    assert_eq!(
        left,
        [
            "controls.png",
            "flight.csv",
            "path.png",
            "rollouts.png",
            "summary.json",
            "tracking.png"
        ],
        "no partial file stays"
    );
    let summary: serde_json::Value = read_json(&dir.join("summary.json"));
    let steps = summary["steps"].as_u64().unwrap();
    assert!((1..72000).contains(&steps), "{summary}");
    let at = summary["interrupted_at_s"].as_f64().unwrap();
    assert!((at - steps as f64 * 0.05).abs() < 1e-9, "{summary}");
    assert_eq!(summary["flown_s"], summary["interrupted_at_s"]);
    assert_eq!(summary["diverged"], false);
    // The log holds every step flown; stdout the same summary.
    let csv = std::fs::read_to_string(dir.join("flight.csv")).unwrap();
    assert_eq!(csv.lines().count() as u64, steps + 1);
    let printed: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(printed["interrupted_at_s"], summary["interrupted_at_s"]);
    common::assert_image(&dir.join("tracking.png"), (1200, 900), 100.0);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn flights_too_long_to_hold_are_refused_naming_the_limit() {
    assert_bad_inputs(&[
        (&["fly", "--duration", "1e9"], "error: --duration 1000000000 s is 20000000000 steps at dt 0.05 s; at most 1000000 steps (50000 s) can be flown"),
        (&["reproduce", "--duration", "1e7"], "error: --duration 10000000 s is 200000000 steps at dt 0.05 s; at most 1000000 steps (50000 s) can be flown"),
        (&["fleet", "--duration", "50000.1"], "error: --duration 50000.1 s is 1000002 steps at dt 0.05 s; at most 1000000 steps (50000 s) can be flown"),
        (&["sweep", "--duration", "1e300"], "steps at dt 0.05 s; at most 1000000 steps (50000 s) can be flown"),
    ]);
    // A reference whose times are Unix timestamps once asked for a flight from 0 to 1.7e9 s
    // (3.5 TB); it is now moved to t = 0 and flies its own second.
    let dir = made_dir("unix-times");
    let csv = write_file(
        &dir,
        "unix.csv",
        "t,x,y,z\n1700000000,0,0,4\n1700000000.5,1,0,4\n1700000001,2,0,4\n",
    );
    let (stdout, stderr) = run_ok(&argv_with(
        "fly --reference {} --samples 64 --backend cpu --json",
        &[&csv],
    ));
    assert!(
        stderr.contains(
            "its times start at 1700000000 s; flown from t = 0 (shifted by -1700000000 s)"
        ),
        "{stderr}"
    );
    let summary: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(summary["flown_s"], 1.0);
    // A scenario file's duration is named by its key.
    let toml = write_file(&dir, "long.toml", "duration_s = 1e8\n");
    assert_bad_input(
        &["fly", "--config", toml.to_str().unwrap()],
        "duration_s = 100000000 s is 2000000000 steps at dt 0.05 s; at most 1000000 steps (50000 s) can be flown",
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_diverged_flight_writes_its_output_and_exits_3() {
    let dir = temp_dir("diverged");
    // Four steps of delay the controller is not told of throw the paper's circle (which
    // stays as it is) off its path within 3 s.
    let (code, stdout, stderr) = run(&argv_with("fly --trajectory circle --delay 4 --samples 256 --backend cpu --duration 5 --json --out {}", &[&dir]));
    assert_eq!(code, Some(3), "{stderr}");
    assert_eq!(
        stderr.trim_end().lines().last().unwrap(),
        "error: circle diverged at 2.10 s of 5 s: the position error passed divergence_threshold_m = 5 m"
    );
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(
        (v["diverged"].as_bool(), v["steps"].as_u64()),
        (Some(true), Some(42))
    );
    assert!(v.get("interrupted_at_s").is_none(), "{v}");
    let (_, help, _) = run(&["--help"]);
    assert!(
        help.contains("3 flown and written, but a flight diverged (fly, reproduce, fleet)"),
        "{help}"
    );
    for name in ["flight.csv", "summary.json", "tracking.png", "flight.gif"] {
        assert!(dir.join(name).is_file(), "{name} written");
    }
    // A fleet where any vehicle diverges exits 3 too, after its table.
    let config = write_file(
        &dir,
        "delayed.toml",
        "duration_s = 5.0\n[mppi]\nsamples = 256\n[disturbance]\ndelay_steps = 3\n",
    );
    let (code, stdout, stderr) = run(&argv_with(
        "fleet --vehicles 2 --config {} --backend cpu -q",
        &[&config],
    ));
    assert_eq!(code, Some(3), "{stderr}");
    assert!(stdout.contains("| 0 | circle | 0 |"), "{stdout}");
    assert_eq!(
        stderr.trim_end(),
        "error: 2 of 2 vehicles diverged: 0 at 3.85 s, 1 at 4.65 s"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_cpu_step_far_over_the_control_period_is_warned_of_before_flying() {
    // K = 2^24 takes a third of a second a step even at 10^9 sample-steps/s, seven control
    // periods: the warning comes first, from a calibration at K = 16384; then the run is
    // stopped rather than flown.
    let mut child = Command::new(env!("CARGO_BIN_EXE_quadmppi"))
        .args(argv(
            "fly --backend cpu --samples 16777216 --duration 0.05 -q",
        ))
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut line = String::new();
    std::io::BufRead::read_line(
        &mut std::io::BufReader::new(child.stderr.take().unwrap()),
        &mut line,
    )
    .unwrap();
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(
        line.starts_with(
            "warning: --samples: 16777216 samples of horizon 20: a control step is estimated at "
        ) && line.contains(" ms on the CPU backend (")
            && line.contains(" ms measured at K = 16384, scaled to K), over the 50 ms control period; the flight will run about "),
        "{line}"
    );
}

#[test]
fn the_summary_names_the_scenario_and_the_shape_actually_flown() {
    let circle = concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/circle.toml");
    let args = argv_with(
        "fly --config {} --trajectory figure8 --duration 1 --samples 32",
        &[&circle],
    );
    let (code, stdout, _) = run(&args);
    assert_eq!(code, Some(0));
    assert!(
        stdout.starts_with("scenario          circle\ntrajectory        figure8\n"),
        "{stdout}"
    );
    let (_, json, _) = run(&[&args[..], &["--json"]].concat());
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert_eq!(
        (&v["scenario"], &v["trajectory"]),
        (&"circle".into(), &"figure8".into())
    );
    // A file without `name` is named after itself, and reports the shape it sets.
    let dir = made_dir("unnamed");
    let file = write_file(
        &dir,
        "my-course.toml",
        "duration_s = 1.0\n[reference]\nshape = \"line\"\n",
    );
    let (v, _) = run_json(&["fly", "--config", file.to_str().unwrap(), "--json"]);
    assert_eq!(v["scenario"], "my-course");
    assert_eq!(v["trajectory"], "line");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_summary_shows_obstacles_and_names_infinite_cost_rollouts() {
    let dir = made_dir("summary-obstacles");
    let file = write_file(&dir, "post.toml", "[[obstacles]]\nkind = \"cylinder\"\nposition_m = [0.0, 0.0, 0.0]\nradius_m = 1.0\nheight_m = 8.0\n");
    let (stdout, _) = run_ok(&argv_with(
        "fly --obstacles {} --duration 1 --samples 64",
        &[&file],
    ));
    assert!(
        stdout.contains("\nobstacles         1: 0 collisions, min clearance "),
        "{stdout}"
    );
    assert!(
        stdout.contains(
            "\nzero-weight       0 of 1280 rollouts (0 collided with an obstacle, 0 went non-finite)\n"
        ),
        "{stdout}"
    );
    assert!(!stdout.contains("non-finite rollouts"), "{stdout}");
    let (_, stdout, _) = run(&["fly", "--duration", "1", "--samples", "64"]);
    assert!(!stdout.contains("obstacles"), "{stdout}");
    assert!(
        stdout.contains("\nzero-weight       0 of 1280 rollouts (went non-finite)\n"),
        "{stdout}"
    );
    assert!(
        stdout.contains("\nkept nominal      0 steps (every rollout at zero weight, or the update non-finite)\n"),
        "{stdout}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn flights_under_one_loop_say_so_instead_of_nan() {
    let (_, stdout, _) = run(&["fly", "--duration", "2", "--samples", "32"]);
    assert!(stdout.contains("(40 steps, 0 loops)\n"), "{stdout}");
    assert!(
        stdout.contains("\nafter loop 1      n/a (under one loop)\n"),
        "{stdout}"
    );
    assert!(!stdout.contains("NaN"), "{stdout}");
    let (_, stdout, _) = run(&["fly", "--duration", "5", "--samples", "32"]);
    assert!(stdout.contains("(100 steps, 1 loop)\n"), "{stdout}");
    let (stdout, _) = run_ok(&["reproduce", "--duration", "1", "--backend", "cpu"]);
    assert!(
        !stdout.contains("NaN") && !stdout.contains("met"),
        "{stdout}"
    );
    assert!(
        stdout.contains("| circle | n/a (under one loop) | n/a (under one loop) | — | n/a (under one loop) | n/a (under one loop) | "),
        "{stdout}"
    );
    assert!(stdout.contains(" | no / no |\n"), "{stdout}");
    let (_, json, _) = run(&["reproduce", "--duration", "1", "--backend", "cpu", "--json"]);
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert!(v[0]["meets_paper_claim"].is_null(), "{v}");
    let (_, stdout, _) = run(&argv(
        "robustness --axes --seeds 1 --duration 1 --backend cpu",
    ));
    assert!(
        stdout.starts_with("1 s of circle, 1 seed per setting\n"),
        "{stdout}"
    );
    assert!(
        stdout.contains("| n/a (under one loop) | n/a (under one loop) |"),
        "{stdout}"
    );
}

#[test]
fn after_loop_1_is_defined_in_the_help() {
    for cmd in ["fly", "reproduce", "sweep"] {
        let (_, help, _) = run(&[cmd, "--help"]);
        assert!(
            help.contains("\"After loop 1\": errors measured only over the plant steps after the first reference period"),
            "{cmd}: {help}"
        );
    }
}

#[test]
fn an_earlier_runs_files_do_not_survive_a_new_run() {
    let dir = temp_dir("rerun");
    let d = dir.to_str().unwrap();
    // A 1 s flight writes the animation too.
    let (code, _, stderr) = run(&argv_with(
        "fly --duration 1 --samples 32 -q --out {}",
        &[&d],
    ));
    assert_eq!(code, Some(0), "{stderr}");
    assert!(dir.join("flight.gif").exists());
    let names = [
        "flight.csv",
        "summary.json",
        "tracking.png",
        "path.png",
        "controls.png",
        "rollouts.png",
        "flight.gif",
    ];
    let wrote = |names: &[&str]| -> Vec<String> {
        names
            .iter()
            .map(|n| format!("wrote {}", dir.join(n).display()))
            .collect()
    };
    assert_eq!(stderr.lines().collect::<Vec<_>>(), wrote(&names));
    std::fs::write(dir.join("notes.txt"), "mine").unwrap();
    // A 21 s flight writes no animation: the old one must go, and say so.
    let (code, _, stderr) = run(&argv_with(
        "fly --duration 21 --samples 32 -q --out {}",
        &[&d],
    ));
    assert_eq!(code, Some(0), "{stderr}");
    assert!(
        !dir.join("flight.gif").exists(),
        "the old flight.gif survived"
    );
    let mut expected = vec![format!(
        "removed 7 files of an earlier run from {d}: {}",
        names.join(", ")
    )];
    expected.extend(wrote(&names[..6]));
    assert_eq!(stderr.lines().collect::<Vec<_>>(), expected);
    assert_eq!(
        std::fs::read_to_string(dir.join("notes.txt")).unwrap(),
        "mine"
    );
    // A reproduce run there removes the fly run's files too, and its own next time.
    let (code, _, stderr) = run(&argv_with(
        "reproduce --duration 1 --backend cpu -q --out {}",
        &[&d],
    ));
    assert_eq!(code, Some(0), "{stderr}");
    assert!(!dir.join("flight.csv").exists());
    assert!(
        stderr.starts_with(&format!("removed 6 files of an earlier run from {d}: ")),
        "{stderr}"
    );
    assert!(
        stderr.ends_with(&format!("wrote {}\n", dir.join("reproduce.json").display())),
        "{stderr}"
    );
    // Seven files for each of the six presets (faithful and precise), then the JSON.
    assert_eq!(stderr.lines().count(), 1 + 6 * 7 + 1, "{stderr}");
    let (_, _, stderr) = run(&argv_with(
        "sweep --samples 32 --duration 1 --backend cpu -q --out {}",
        &[&d],
    ));
    assert!(
        stderr.starts_with(&format!(
            "removed 43 files of an earlier run from {d}: reproduce.json, circle/flight.csv, "
        )),
        "{stderr}"
    );
    assert!(
        !dir.join("circle").exists(),
        "the emptied preset folder stays"
    );
    assert_eq!(
        stderr.lines().skip(1).collect::<Vec<_>>(),
        wrote(&["sweep.json", "sweep.md", "sweep.png"])
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn animate_without_somewhere_to_write_is_refused() {
    assert_bad_inputs(&[
        (
            &["fly", "--animate"],
            "error: --animate needs --out DIR: the animation is written there as flight.gif",
        ),
        (
            &["reproduce", "--animate"],
            "error: --animate needs --out DIR: the animation is written there as flight.gif",
        ),
    ]);
    let dir = temp_dir("sweep-animate");
    assert_bad_input(
        &["sweep", "--animate", "--out", dir.to_str().unwrap()],
        "error: --animate: sweep writes no animation; for one K use `quadmppi fly --samples K --out DIR --animate`",
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bench_reports_each_rows_own_peak_memory() {
    // The scalar row runs after the lanes row at the same K. As the process's maximum so
    // far it could only be as large or larger; per row it is smaller (one thread, fewer
    // buffers).
    let (v, _) = run_json(&argv(
        "bench --backend cpu --with-scalar --samples 262144 --iters 1 --json -q",
    ));
    let peak = |i: usize| {
        v[i]["peak_rss_mib"]
            .as_f64()
            .expect("Linux reports the peak")
    };
    assert_eq!(v[1]["path"], "scalar");
    assert!(
        peak(1) < peak(0),
        "scalar {} MiB, lanes {} MiB",
        peak(1),
        peak(0)
    );
}

#[test]
fn every_fly_option_shows_its_default_and_sweep_says_what_out_writes() {
    let (_, help, _) = run(&["fly", "--help"]);
    // Each option block: from its `--name <VALUE>` line to the next option.
    let mut blocks: Vec<String> = Vec::new();
    for line in help.lines() {
        let indent = line.len() - line.trim_start().len();
        if indent <= 6 && line.trim_start().starts_with('-') {
            blocks.push(String::new());
        }
        if let Some(b) = blocks.last_mut() {
            b.push_str(line);
            b.push('\n');
        }
    }
    assert!(blocks.len() > 20, "{help}");
    for b in &blocks {
        let takes_value = b.lines().next().unwrap().contains('<');
        if takes_value {
            assert!(b.contains("[default: "), "no default shown: {b}");
        }
    }
    for expected in [
        "[default: circle, or the file's shape]",
        "[default: the scenario's; 400 for the presets]",
        "[default: the scenario's; 500 for the presets]",
        "[default: the scenario's; auto for the presets]",
        "[default: none, nothing is written]",
    ] {
        assert!(help.contains(expected), "fly --help lacks {expected:?}");
    }
    let (_, help, _) = run(&["sweep", "--help"]);
    assert!(
        help.contains("Write sweep.md (the table), sweep.json (one flight summary per K) and sweep.png (RMS and max error after loop 1 against K) into this directory"),
        "{help}"
    );
    assert!(!help.contains("per-step CSV"), "{help}");
    assert!(
        !help.contains("--animate"),
        "sweep offers --animate: {help}"
    );
}

#[test]
fn mistypes_keep_clap_suggestions_and_value_lists_on_one_line() {
    assert_bad_inputs(&[
        (&["fyl"], "error: unrecognized subcommand 'fyl'; tip: a similar subcommand exists: 'fly'"),
        (&["fly", "--trajectory", "circel"], "error: invalid value 'circel' for '--trajectory <TRAJECTORY>' [possible values: circle, figure8, tilted-circle, precise-circle, precise-figure8, precise-tilted-circle]; tip: a similar value exists: 'circle'"),
        (&["fly", "--sampels", "3"], "error: unexpected argument '--sampels' found; tip: a similar argument exists: '--samples'"),
        // The project's own errors stay one line, with no tip.
        (&["fly", "--duration", "-1"], "error: invalid value '-1' for '--duration <S>': must be a positive finite number (got -1)"),
    ]);
}

#[test]
fn fly_reference_flies_a_csv_path_and_refuses_a_bad_one_naming_row_and_column() {
    let dir = made_dir("reference");
    let good = dir.join("line.csv");
    let mut text = String::from("t,x,y,z\n");
    for i in 0..=40 {
        let t = i as f64 * 0.1;
        text += &format!("{t},{},0,4\n", 0.5 * t);
    }
    std::fs::write(&good, text).unwrap();
    let (v, _) = run_json(&argv_with(
        "fly --reference {} --backend cpu --samples 64 --json -q",
        &[&good],
    ));
    assert_eq!(v["trajectory"], "line.csv");
    // Without --duration the flight lasts until the file's last time.
    assert_eq!(v["steps"], 80);
    assert!(v["rms_position_error_m"].as_f64().unwrap() < 0.5, "{v}");

    let bad = write_file(&dir, "bad.csv", "t,x,y,z\n0,0,0,4\n0.1,0,zero,4\n");
    let out_dir = dir.join("out");
    assert_bad_input(
        &argv_with("fly --reference {} --out {}", &[&bad, &out_dir]),
        &format!(
            "error: --reference: {}: row 3, column y: \"zero\" is not a number",
            bad.display()
        ),
    );
    assert!(!out_dir.exists(), "nothing is written for bad input");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn fleet_flies_every_vehicle_and_writes_its_summary_table_and_picture() {
    let dir = temp_dir("fleet");
    let (v, stderr) = run_json(&argv_with("fleet --vehicles 5 --duration 6 --shapes circle,tilted-circle --backend cpu --out {} --json", &[&dir]));
    assert_eq!(v["vehicles"], 5);
    assert_eq!(v["batched"], true);
    assert_eq!(v["steps"], 120);
    assert_eq!(v["diverged"], 0);
    let flights = v["flights"].as_array().unwrap();
    assert_eq!(flights.len(), 5);
    let shapes: Vec<&str> = flights
        .iter()
        .map(|f| f["trajectory"].as_str().unwrap())
        .collect();
    assert_eq!(
        shapes,
        [
            "circle",
            "tilted-circle",
            "circle",
            "tilted-circle",
            "circle"
        ]
    );
    for (b, f) in flights.iter().enumerate() {
        assert_eq!(f["seed"], b);
        // Each shape flies its own preset: the tilted circles the tilted-circle preset's.
        assert_eq!(f["scenario"], format!("{}#{b}", shapes[b]));
        let rms = f["rms_position_error_m"].as_f64().unwrap();
        assert!(rms > 0.0 && rms < 0.5, "vehicle {b}: {rms}");
    }
    let worst = v["worst_rms_position_error_m"].as_f64().unwrap();
    let most = flights
        .iter()
        .map(|f| f["rms_position_error_m"].as_f64().unwrap())
        .fold(0.0, f64::max);
    assert_eq!(worst, most);
    let csv = std::fs::read_to_string(dir.join("fleet.csv")).unwrap();
    assert_eq!(csv.lines().count(), 6, "{csv}");
    assert!(csv.starts_with("vehicle,scenario,trajectory,seed,steps,diverged,"));
    assert!(csv
        .lines()
        .nth(2)
        .unwrap()
        .starts_with("1,tilted-circle#1,tilted-circle,1,120,false,"));
    common::assert_image(&dir.join("fleet.png"), (1200, 900), 100.0);
    for name in ["fleet.json", "fleet.csv", "fleet.png"] {
        assert!(
            stderr.contains(&format!("wrote {}", dir.join(name).display())),
            "{stderr}"
        );
    }
    // The readable table, and the one-by-one baseline flying the same flights.
    let text = quadmppi(&argv(
        "fleet --vehicles 2 --duration 2 --backend cpu --separate",
    ));
    let text = String::from_utf8_lossy(&text.stdout);
    assert!(text.starts_with("fleet of 2 vehicles on cpu ("), "{text}");
    assert!(
        text.contains("one batch per vehicle per step (--separate)"),
        "{text}"
    );
    assert!(text.contains("| 1 | circle | 1 |"), "{text}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_fleet_flies_each_vehicle_through_its_own_course_and_reports_its_clearance() {
    let dir = temp_dir("fleet-forest");
    let (v, stderr) = run_json(&argv_with("fleet --config scenarios/obstacles-forest.toml --vehicles 4 --samples 256 --backend cpu --out {} --json", &[&dir]));
    assert!(!stderr.contains("warning"), "{stderr}");
    let flights = v["flights"].as_array().unwrap();
    assert_eq!(flights.len(), 4);
    // Each vehicle's forest moves with its path, so every vehicle threads its trunks (2 m
    // apart: at most 0.5 m clear of the nearest between two of them), as a lone `fly` of
    // the forest does (0.26 m clearance, no collision); measured 0.21-0.26 m at K = 256. A
    // forest left where it stands would leave vehicles 0 and 1 1.5 m clear beside it.
    let mut least = f64::INFINITY;
    for (b, f) in flights.iter().enumerate() {
        let clearance = f["min_clearance_m"].as_f64().unwrap();
        assert!(
            clearance > 0.0 && clearance < 0.5,
            "vehicle {b}: min clearance {clearance} m"
        );
        assert_eq!(f["collisions"], 0, "vehicle {b}");
        least = least.min(clearance);
    }
    assert_eq!(v["collisions"], 0);
    assert_eq!(v["vehicles_collided"], 0);
    assert_eq!(v["min_clearance_m"].as_f64().unwrap(), least);
    let csv = std::fs::read_to_string(dir.join("fleet.csv")).unwrap();
    assert!(
        csv.lines()
            .next()
            .unwrap()
            .ends_with(",recovery_steps,collisions,min_clearance_m,limit_violations"),
        "{csv}"
    );
    assert!(csv.lines().nth(1).unwrap().contains(",0,0."), "{csv}");
    // fleet.png draws each vehicle's forest in a light shade of its colour: vehicle 1's
    // (red) 32 trunks cover 4758 pixels, vehicle 0's (blue) 2391, half of them under vehicle
    // 1's; the legend's swatch of each shade is a few dozen.
    let png = image::open(dir.join("fleet.png")).unwrap().to_rgb8();
    for (b, shade) in [(0, [188u8, 214, 233]), (1, [243, 190, 191])] {
        let count = png.pixels().filter(|p| p.0 == shade).count();
        assert!(count > 1000, "vehicle {b}'s obstacles: {count} pixels");
    }
    // The table gets collisions and clearance columns.
    let text = quadmppi(&argv("fleet --config scenarios/obstacles-forest.toml --vehicles 2 --duration 0.5 --samples 64 --backend cpu"));
    let text = String::from_utf8_lossy(&text.stdout);
    assert!(
        text.contains("\n  obstacles: 0 collisions on 0/2 vehicles; min clearance "),
        "{text}"
    );
    assert!(
        text.contains("| vehicle | trajectory | seed | RMS | max | RMS after 2 s | diverged | collisions | min clearance |\n|---|---|---|---|---|---|---|---|---|\n| 0 | line | 0 | "),
        "{text}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_mixed_precise_fleet_flies_each_shape_with_its_own_presets_settings() {
    let (v, stderr) = run_json(&argv("fleet --trajectory precise-circle --shapes circle,figure8 --vehicles 4 --duration 20 --samples 512 --backend cpu --json"));
    assert!(
        !stderr.contains("warning"),
        "every shape has its preset: {stderr}"
    );
    assert_eq!(v["settings_groups"], 2);
    for (b, f) in v["flights"].as_array().unwrap().iter().enumerate() {
        let preset = if b % 2 == 0 {
            "precise-circle"
        } else {
            "precise-figure8"
        };
        assert_eq!(f["scenario"], format!("{preset}#{b}"));
        let rms = f["rms_position_error_m"].as_f64().unwrap();
        // With the circle's cost and started on a lobe, the figure-8s flew 2.2 m RMS; with
        // their own preset's, started at a centre crossing, 0.27-0.29 m (the circles 0.27-0.28
        // m) over seeds 0, 10 and 20, the start transient included.
        assert!(rms < 0.4, "vehicle {b} ({preset}): RMS {rms} m");
    }
}

/// Runs a short, cheap flight and returns its stderr's warning lines.
fn warnings_of(args: &[&str]) -> Vec<String> {
    let mut all = args.to_vec();
    all.extend(argv("--duration 0.2 --samples 32 --backend cpu --quiet"));
    let out = quadmppi(&all);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{args:?}: {stderr}");
    stderr
        .lines()
        .filter(|l| l.starts_with("warning"))
        .map(str::to_string)
        .collect()
}

#[test]
fn a_scenario_file_keeps_its_settings_over_a_preset_and_warns_once_naming_them() {
    assert_eq!(
        warnings_of(&["fly", "--config", "scenarios/circle.toml", "--trajectory", "precise-circle"]),
        ["warning: --trajectory precise-circle with --config scenarios/circle.toml sets only the reference shape (circle) and keeps the file's [cost], [mppi] and [pid], not precise-circle's; drop --config to fly precise-circle's own settings"]
    );
    assert_eq!(
        warnings_of(&["fly", "--config", "scenarios/circle.toml", "--trajectory", "figure8"]),
        ["warning: --trajectory figure8 with --config scenarios/circle.toml sets only the reference shape (figure8) and keeps the file's [cost] and [mppi], not figure8's; drop --config to fly figure8's own settings"]
    );
    // The file is the preset: nothing is kept over it.
    assert!(warnings_of(&argv(
        "fly --config scenarios/circle.toml --trajectory circle"
    ))
    .is_empty());
    assert_eq!(
        warnings_of(&["fleet", "--vehicles", "2", "--config", "scenarios/obstacles-forest.toml", "--shapes", "line,figure8,circle"]),
        ["warning: --shapes figure8, circle with --config scenarios/obstacles-forest.toml: every vehicle keeps the file's model, cost, sampling and PID, not its shape's preset's; drop --config to fly each shape with its preset's"]
    );
    // With --shapes the file's settings warning comes once, not once for --trajectory too.
    assert_eq!(
        warnings_of(&["fleet", "--vehicles", "2", "--config", "scenarios/circle.toml", "--trajectory", "precise-circle", "--shapes", "circle,figure8"]),
        ["warning: --shapes figure8 with --config scenarios/circle.toml: every vehicle keeps the file's model, cost, sampling and PID, not its shape's preset's; drop --config to fly each shape with its preset's"]
    );
    assert_eq!(
        warnings_of(&["fleet", "--vehicles", "2", "--config", "scenarios/circle.toml", "--trajectory", "precise-circle"]),
        ["warning: --trajectory precise-circle with --config scenarios/circle.toml sets only the reference shape (circle) and keeps the file's [cost], [mppi] and [pid], not precise-circle's; drop --config to fly precise-circle's own settings"]
    );
    assert_eq!(
        warnings_of(&["fleet", "--vehicles", "2", "--trajectory", "precise-circle", "--shapes", "circle,line"]),
        ["warning: --shapes line: no preset flies it, so its vehicles keep precise-circle's settings"]
    );
}

#[test]
fn bad_fleet_input_names_what_is_wrong() {
    assert_bad_inputs(&[
        (&["fleet", "--vehicles", "0"], "error: invalid value '0' for '--vehicles <B>': 0 is not in 1..=4096"),
        (&["fleet", "--spread", "-1"], "error: invalid value '-1' for '--spread <M>': must be a non-negative finite number (got -1)"),
        (&["fleet", "--shapes", "circle,square"], "error: invalid value 'square' for '--shapes <LIST>'"),
        (&["fleet", "--config", "/nonexistent/fleet.toml"], "/nonexistent/fleet.toml"),
        (&["bench", "--vehicles", "0"], "error: invalid value '0' for '--vehicles <B>': 0 is not in 1..=4096"),
    ]);
}

#[test]
fn bench_times_a_fleet_beside_its_separate_batches() {
    let (v, _) = run_json(&argv(
        "bench --backend cpu --samples 64 --iters 2 --vehicles 3 --json",
    ));
    let rows = v.as_array().unwrap();
    assert_eq!(rows.len(), 2);
    for (row, batched) in rows.iter().zip([true, false]) {
        assert_eq!(row["vehicles"], 3);
        assert_eq!(row["batched"], batched);
        assert_eq!(row["samples"], 64);
        let rate = row["sample_steps_per_s"].as_f64().unwrap();
        let ms = row["ms_per_iter_median"].as_f64().unwrap();
        // B·K·N per median step.
        assert!(
            (rate - 3.0 * 64.0 * 20.0 / (ms * 1e-3)).abs() <= 1e-6 * rate,
            "{row}"
        );
    }
    let text = quadmppi(&argv(
        "bench --backend cpu --samples 64 --iters 2 --vehicles 2",
    ));
    let text = String::from_utf8_lossy(&text.stdout);
    assert!(
        text.contains("| 2 (fleet) |") && text.contains("| 2 (separate) |"),
        "{text}"
    );
    assert!(text.contains("lanes fleet/separate"), "{text}");
}

#[test]
fn a_csv_path_is_flown_over_its_own_times_and_its_loops_come_from_the_file() {
    let dir = made_dir("reference-late");
    // A circle of radius 2 m, one loop every 5 s, its times from 10 s to 20 s.
    let circle = dir.join("late-circle.csv");
    let mut text = String::from("time_s,x_m,y_m,z_m\n");
    for i in 0..=100 {
        let t = i as f64 * 0.1;
        let a = std::f64::consts::TAU * t / 5.0;
        text += &format!("{},{},{},4\n", 10.0 + t, 2.0 * a.cos(), 2.0 * a.sin());
    }
    std::fs::write(&circle, text).unwrap();
    let (stdout, stderr) = run_ok(&argv_with(
        "fly --reference {} --backend cpu --samples 256 --json -q",
        &[&circle],
    ));
    assert_eq!(
        stderr.trim_end(),
        format!(
            "note: --reference {}: its times start at 10 s; flown from t = 0 (shifted by -10 s)",
            circle.display()
        )
    );
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(v["steps"], 200, "{v}");
    assert_eq!(v["loops_completed"], 2, "the file's own 5 s loop: {v}");
    assert!(v.get("settle_s").is_none(), "{v}");
    let rms = v["rms_position_error_m"].as_f64().unwrap();
    let late = v["rms_position_error_after_first_loop_m"].as_f64().unwrap();
    println!("late circle: RMS {rms:.3} m, after loop 1 {late:.3} m");
    assert!(rms < 0.5 && late < 0.5, "{v}");

    // A path that does not come back: no loops, a settle window; units converted.
    let line = dir.join("line-mm.csv");
    let mut text = String::from("t_ms,x_mm,y_mm,z_mm\n");
    for i in 0..=30 {
        text += &format!("{},{},0,4000\n", i * 100, i * 50);
    }
    std::fs::write(&line, text).unwrap();
    let (stdout, stderr) = run_ok(&argv_with(
        "fly --reference {} --backend cpu --samples 64 -q",
        &[&line],
    ));
    assert!(
        stderr.is_empty(),
        "a file starting at 0 is not shifted: {stderr}"
    );
    assert!(
        stdout.contains("\nflown             3.00 s of 3 s (60 steps)\n"),
        "{stdout}"
    );
    assert!(stdout.contains("\nafter 2 s         RMS "), "{stdout}");

    let feet = write_file(&dir, "feet.csv", "t,x_ft,y,z\n0,0,0,4\n0.1,0,0,4\n");
    assert_bad_input(
        &["fly", "--reference", feet.to_str().unwrap()],
        &format!(
            "error: --reference: {}: row 1, column x_ft: unknown unit \"ft\" for x (expected m, cm, mm)",
            feet.display()
        ),
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn help_shows_no_rustdoc_links_and_bench_takes_backend_auto() {
    let commands = [
        "fly",
        "reproduce",
        "bench",
        "adapters",
        "sweep",
        "presets",
        "robustness",
        "fleet",
    ];
    for cmd in commands {
        let (code, help, _) = run(&[cmd, "--help"]);
        assert_eq!(code, Some(0), "{cmd}");
        assert!(help.contains("Usage: quadmppi"), "{cmd}: {help}");
        for link in ["[`", "`]", "]("] {
            assert!(!help.contains(link), "{cmd} --help shows {link:?}: {help}");
        }
    }
    let (rows, _) = run_json(&argv(
        "bench --backend auto --samples 64 --iters 1 --json -q",
    ));
    assert_eq!(
        rows.as_array().unwrap().len(),
        1,
        "one backend, one K: {rows}"
    );
}

#[test]
fn seed_out_and_obstacle_file_errors_say_what_is_wrong() {
    assert_bad_inputs(&[
        (&["fly", "--seed", "-1"], "error: invalid value '-1' for '--seed <N>': -1 is not an integer in 0..=18446744073709551615"),
        (&["fleet", "--seed", "-1"], "error: invalid value '-1' for '--seed <N>': -1 is not an integer in 0..=18446744073709551615"),
        (&["sweep", "--seed", "18446744073709551616"], "error: invalid value '18446744073709551616' for '--seed <N>': 18446744073709551616 is not an integer in 0..=18446744073709551615"),
    ]);
    let dir = made_dir("input-errors");
    let file = write_file(&dir, "taken", b"a file");
    assert_bad_input(
        &["fly", "--duration", "1", "--out", file.to_str().unwrap()],
        &format!(
            "error: --out {}: is an existing file, not a directory",
            file.display()
        ),
    );
    let obstacles = write_file(&dir, "obstacles.toml", "[[obstacles]]\nkind = \"sphere\"\nposition_m = [0.0, 0.0, 4.0]\nradius_m = 1.0\n\n[[obstacles]]\nkind = \"sphere\"\nposition_m = [1.0, 0.0, 4.0]\nradius_m = -2.0\n");
    let o = obstacles.to_str().unwrap();
    assert_bad_input(
        &["fly", "--obstacles", o],
        &format!(
            "error: --obstacles: {}:9: obstacles[1].radius_m must be a positive finite number (got -2)",
            obstacles.display()
        ),
    );
    let scenario = write_file(&dir, "scenario.toml", "duration_s = 1.0\n\n[[obstacles]]\nkind = \"cylinder\"\nposition_m = [0.0, 0.0, 0.0]\nradius_m = 1.0\nheight_m = 0.0\n");
    assert_bad_input(
        &["fly", "--config", scenario.to_str().unwrap()],
        &format!(
            "error: {}:7: obstacles[0].height_m must be a positive finite number (got 0)",
            scenario.display()
        ),
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_reference_that_breaks_a_declared_limit_is_refused_naming_it_and_writes_nothing() {
    let dir = made_dir("limits");
    let boxed = write_file(
        &dir,
        "boxed.toml",
        "name = \"boxed\"\nduration_s = 2.0\n[limits]\nbox_min_m = [-3.0, -5.0, 0.0]\nbox_max_m = [3.0, 5.0, 8.0]\n",
    );
    let tilted = write_file(
        &dir,
        "tilted.toml",
        "name = \"tilted\"\n[limits]\nmax_tilt_deg = 200.0\n",
    );
    let out = dir.join("out");
    let out = out.to_str().unwrap();
    assert_bad_inputs(&[
        (
            &["fly", "--altitude", "-5", "--floor", "0.5", "--out", out],
            "error: limits.floor_m = 0.5 m is above the reference, at z = -5 m at t = 0 s",
        ),
        (
            &["fly", "--ceiling", "3", "--out", out],
            "error: limits.ceiling_m = 3 m is below the reference, at z = 4 m at t = 0 s",
        ),
        (
            &["fly", "--trajectory", "figure8", "--max-speed", "3", "--out", out],
            "error: limits.max_speed_m_s = 3 m/s is below the reference's speed, 7.109 m/s at t = 0 s",
        ),
        (
            &["fly", "--config", boxed.to_str().unwrap(), "--out", out],
            "error: limits.box_max_m[0] = 3 m is below the reference, at x = 4 m at t = 0 s",
        ),
        (
            &["fleet", "--vehicles", "2", "--ceiling", "3.9", "--out", out],
            "error: vehicle 0: limits.ceiling_m = 3.9 m is below the reference, at z = 4 m at t = 0 s",
        ),
        (
            &["fly", "--floor", "5", "--ceiling", "4"],
            "error: limits.ceiling_m must be above limits.floor_m = 5 m (got 4)",
        ),
        (
            &["fly", "--max-tilt", "200"],
            "error: limits.max_tilt_deg must be in (0, 180) degrees (got 200)",
        ),
        (
            &["fly", "--max-tilt", "0"],
            "error: invalid value '0' for '--max-tilt <DEG>': must be a positive finite number (got 0)",
        ),
        (
            &["fly", "--obstacle-margin", "-1"],
            "error: invalid value '-1' for '--obstacle-margin <M>': must be a positive finite number (got -1)",
        ),
        (
            &["fly", "--config", tilted.to_str().unwrap()],
            "tilted.toml:3: limits.max_tilt_deg must be in (0, 180) degrees (got 200)",
        ),
    ]);
    assert!(!dir.join("out").exists(), "a refused flight made its --out");
    // Without a floor a path under the ground is flown, with a note saying so.
    let (_, stderr) = run_ok(&["fly", "--altitude", "-5", "--duration", "0.2", "-q"]);
    assert_eq!(
        stderr.trim_end(),
        "note: the reference goes below the ground (z = 0), at z = -5 m at t = 0 s; flown \
         without a floor (declare one with --floor or limits.floor_m)"
    );
}

#[test]
fn declared_limits_are_counted_in_fly_and_fleet_summaries() {
    let (v, _) = run_json(&argv(
        "fly --duration 2 --samples 256 --backend cpu --floor 3.5 --max-tilt 45 --json -q",
    ));
    let l = &v["limit_violations"];
    assert_eq!(
        (
            &l["floor"],
            &l["ceiling"],
            &l["box"],
            &l["tilt"],
            &l["speed"]
        ),
        (&0.into(), &0.into(), &0.into(), &0.into(), &0.into()),
        "{l}"
    );
    assert!(l["lowest_m"].as_f64().unwrap() > 3.5, "{l}");
    assert!(l["max_tilt_deg"].as_f64().unwrap() < 45.0, "{l}");
    let (v, _) = run_json(&["fly", "--duration", "1", "--samples", "64", "--json", "-q"]);
    assert!(v.get("limit_violations").is_none(), "none declared: {v}");
    // The circle banks 33° at 5 m/s on its 4 m radius. A 20° limit of weight 0 is only
    // watched: the flight is the free one, and its steps past 20° are counted as tilt.
    let dir = made_dir("watched");
    let watched = write_file(
        &dir,
        "watched.toml",
        "name = \"watched\"\n[limits]\nmax_tilt_deg = 20.0\nweight = 0.0\n",
    );
    let flight = |extra: &[&str]| {
        let mut args = argv("fly --duration 3 --samples 256 --backend cpu --json -q");
        args.extend_from_slice(extra);
        run_json(&args).0
    };
    let v = flight(&["--config", watched.to_str().unwrap()]);
    let free = flight(&[]);
    let l = &v["limit_violations"];
    assert!(l["tilt"].as_u64().unwrap() > 0, "{l}");
    assert_eq!(l["floor"], 0, "{l}");
    assert!(l["max_tilt_deg"].as_f64().unwrap() > 30.0, "{l}");
    assert_eq!(v["rms_position_error_m"], free["rms_position_error_m"]);
    let (v, _) = run_json(&argv(
        "fleet --vehicles 2 --duration 1 --samples 64 --backend cpu --max-tilt 60 --json -q",
    ));
    assert_eq!(v["limit_violations"], 0, "{}", v["limit_violations"]);
    let (v, _) = run_json(&argv(
        "robustness --axes --seeds 1 --duration 1 --backend cpu --max-speed 20 --json -q",
    ));
    let rows = v.as_array().unwrap();
    assert_eq!(rows.len(), 9);
    assert!(rows.iter().all(|r| r["limit_violations"] == 0), "{v}");
}

#[test]
fn the_observer_flag_reports_its_estimate_and_conflicts_with_its_opposite() {
    let fly = |extra: &[&str]| {
        let mut args = argv("fly --trajectory precise-circle --duration 4 --samples 256 --backend cpu --mass-error 0.2 --wind 3 --json -q");
        args.extend_from_slice(extra);
        quadmppi(&args)
    };
    let on = fly(&["--observer"]);
    assert!(
        on.status.success(),
        "{}",
        String::from_utf8_lossy(&on.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&on.stdout).unwrap();
    // A 20 % heavier plant gives 1/1.2 = 0.83 of the model's thrust.
    let efficiency = v["last_thrust_efficiency"].as_f64().unwrap();
    assert!((0.78..0.88).contains(&efficiency), "{efficiency}");
    assert!(v["mean_disturbance_m_s2"].as_f64().unwrap() > 0.0);
    assert_eq!(v["last_disturbance_m_s2"].as_array().unwrap().len(), 3);
    let off = fly(&["--no-observer"]);
    assert!(
        off.status.success(),
        "{}",
        String::from_utf8_lossy(&off.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&off.stdout).unwrap();
    assert!(v.get("last_thrust_efficiency").is_none(), "{v}");
    assert!(v.get("mean_disturbance_m_s2").is_none(), "{v}");
    let both = fly(&["--observer", "--no-observer"]);
    assert_eq!(both.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&both.stderr)
            .contains("the argument '--observer' cannot be used with '--no-observer'"),
        "{}",
        String::from_utf8_lossy(&both.stderr)
    );
}

/// `--rate` flies a preset at another control rate with its settings' meaning kept (the
/// summary says the period and the look-ahead), and refuses what it cannot keep, naming
/// the flag; the schedule's flags are checked like any other.
#[test]
fn a_rate_keeps_the_look_ahead_and_refuses_what_it_cannot_keep() {
    let (v, _) = run_json(&argv("fly --trajectory precise-circle --rate 100 --duration 0.5 --samples 64 --backend cpu --json"));
    assert_eq!(v["control_period_s"], 0.01);
    assert_eq!(v["horizon"], 26);
    assert!(
        (v["look_ahead_s"].as_f64().unwrap() - 1.0).abs() < 1e-9,
        "{v}"
    );
    assert_eq!(v["steps"], 50);
    // --horizon after --rate counts steps of the new period.
    let (v, _) = run_json(&argv(
        "fly --rate 50 --horizon 30 --duration 0.2 --samples 32 --backend cpu --json",
    ));
    assert_eq!(
        (v["horizon"].as_u64(), v["control_period_s"].as_f64()),
        (Some(30), Some(0.02))
    );
    assert_bad_inputs(&[
        (
            &["fly", "--rate", "0"],
            "invalid value '0' for '--rate <HZ>'",
        ),
        (
            &["fly", "--rate", "2000", "--duration", "1"],
            "--rate 2000: must be in (0, 1000] Hz (got 2000)",
        ),
        (
            &argv("fly --look-ahead 2 --step-growth 1.5 --rate 100 --duration 1"),
            "mppi.max_step_s lets horizon step 6 last 0.1139 s",
        ),
        (
            &["fly", "--step-growth", "5"],
            "invalid value '5' for '--step-growth <G>'",
        ),
    ]);
}

#[test]
fn a_vehicle_file_replaces_the_model_and_a_bad_one_is_refused() {
    let crazyflie = concat!(env!("CARGO_MANIFEST_DIR"), "/vehicles/crazyflie.toml");
    let (v, _) = run_json(&argv_with("fly --trajectory precise-circle --vehicle {} --rate 100 --scale 0.5 --period 3.14159 --altitude 1 --duration 1 --samples 256 --backend cpu --json", &[&crazyflie]));
    assert_eq!(v["steps"], 100);
    assert_eq!(v["diverged"], false);
    // A 30 g vehicle on a 0.5 m circle: its thrust changes are in centinewtons.
    assert!(v["mean_thrust_change_n"].as_f64().unwrap() < 0.01, "{v}");
    let dir = made_dir("bad-vehicle");
    let bad = write_file(
        &dir,
        "bad.toml",
        "[vehicle]\nname = \"bad\"\nmass_kg = 0.5\nthrust_max_n = 0.2\nthrust_min_n = 0.3\nrate_time_constant_s = 0.1\n",
    );
    let missing = dir.join("missing.toml");
    assert_bad_inputs(&[
        (
            &["fly", "--vehicle", bad.to_str().unwrap(), "--duration", "1"],
            "--vehicle: ",
        ),
        (
            &["fly", "--vehicle", bad.to_str().unwrap(), "--duration", "1"],
            "bad.toml:4: vehicle.thrust_max_n must exceed vehicle.thrust_min_n (0.2 <= 0.3)",
        ),
        (
            &argv_with("fleet --vehicle {} --duration 1", &[&missing]),
            "missing.toml: cannot read",
        ),
    ]);
}

#[test]
fn identify_fits_a_vehicle_to_a_log_and_refuses_a_log_that_excites_nothing() {
    use quadmppi::config::VehicleConfig;
    use quadmppi::harness::identify::{log_to_csv, simulate_log};
    let truth = VehicleConfig {
        name: "truth".into(),
        mass_kg: 0.5,
        thrust_min_n: 0.0,
        thrust_max_n: 50.0,
        rate_time_constant_s: 0.3,
        rate_damping: 0.0,
        linear_drag: 0.2,
        delay_s: 0.06,
        ..VehicleConfig::paper()
    };
    let dir = made_dir("identify");
    let log = write_file(
        &dir,
        "flight-log.csv",
        log_to_csv(&simulate_log(&truth, 0.02, 1500)),
    );
    let out = dir.join("identified.toml");
    let (stdout, stderr) = run_ok(&argv_with("identify {} --out {}", &[&log, &out]));
    assert!(stdout.is_empty());
    assert_eq!(stderr, format!("wrote {}\n", out.display()));
    let found = quadmppi::harness::scenario_file::load_vehicle(&out).unwrap();
    assert_eq!(found.name, "flight-log");
    assert!((found.mass_kg / 0.5 - 1.0).abs() < 0.01, "{found:?}");
    assert!(
        (found.rate_time_constant_s / 0.3 - 1.0).abs() < 0.01,
        "{found:?}"
    );
    assert!((found.delay_s - 0.06).abs() < 1e-9, "{found:?}");
    let text = std::fs::read_to_string(&out).unwrap();
    assert!(text.contains("# 1 s open-loop prediction"), "{text}");
    // The log's step and the delay as a log's clock gives them, not as their floats sum.
    assert!(text.contains(" (0.02 s steps).\n"), "{text}");
    assert!(text.contains("; delay 3 steps (0.06 s).\n"), "{text}");
    assert!(text.contains("\ndelay_s = 0.06\n"), "{text}");
    let one_step = write_file(
        &dir,
        "one-step.csv",
        log_to_csv(&simulate_log(
            &VehicleConfig {
                delay_s: 0.02,
                ..truth.clone()
            },
            0.02,
            1500,
        )),
    );
    let (stdout, _) = run_ok(&argv_with("identify {}", &[&one_step]));
    assert!(stdout.contains("; delay 1 step (0.02 s).\n"), "{stdout}");
    let (v, _) = run_json(&["identify", log.to_str().unwrap(), "--json", "--name", "x"]);
    assert_eq!(v["delay_steps"], 3);
    assert_eq!(v["vehicle"]["name"], "x");
    assert!(v["prediction_error_1s_m"].as_f64().unwrap() < 0.01, "{v}");
    // Hovering still excites nothing; a log without a column says which it needs.
    let hover = (0..100)
        .map(|i| format!("{},0,0,1,1,0,0,0,0,0,0,0,0,0,11.87,0,0,0", i as f64 * 0.05))
        .collect::<Vec<_>>()
        .join("\n");
    let header = quadmppi::harness::identify::LOG_COLUMNS.join(",");
    let still = write_file(&dir, "still.csv", format!("{header}\n{hover}\n"));
    let partial = write_file(&dir, "partial.csv", "t_s,px\n0,0\n");
    let missing = dir.join("missing.csv");
    assert_bad_inputs(&[
        (
            &["identify", still.to_str().unwrap()],
            "still.csv: the rate commands hardly change (largest standard deviation 0.00e0 rad/s): rate_time_constant_s cannot be identified",
        ),
        (&["identify", partial.to_str().unwrap()], "partial.csv: no column `py`"),
        (&["identify", missing.to_str().unwrap()], "missing.csv: cannot read"),
    ]);
    assert!(!dir.join("missing.toml").exists());
}

#[test]
fn a_path_that_never_comes_back_counts_no_loops() {
    // The forest's line is flown once and held: no loop, the errors after its 2 s settle.
    let (stdout, _) = run_ok(&argv(
        "fly --config scenarios/obstacles-forest.toml --duration 3 --samples 64 --backend cpu",
    ));
    assert!(stdout.contains("(60 steps)\n"), "{stdout}");
    assert!(stdout.contains("\nafter 2 s         RMS "), "{stdout}");
    assert!(!stdout.contains("loop"), "{stdout}");
    let (stdout, _) = run_ok(&argv(
        "fleet --config scenarios/obstacles-forest.toml --vehicles 2 --duration 3 --samples 64 --backend cpu",
    ));
    assert!(stdout.contains("; after 2 s: "), "{stdout}");
    assert!(stdout.contains("| RMS after 2 s |"), "{stdout}");
    assert!(!stdout.contains("loop"), "{stdout}");
}

#[test]
fn a_fleet_under_one_loop_says_so_once() {
    let (stdout, _) = run_ok(&argv(
        "fleet --vehicles 3 --trajectory precise-circle --samples 64 --duration 1 --backend cpu",
    ));
    assert!(
        stdout.contains("; after loop 1: n/a (under one loop)\n"),
        "{stdout}"
    );
    assert!(!stdout.contains("inf"), "{stdout}");
    let (v, _) = run_json(&argv(
        "fleet --vehicles 3 --trajectory precise-circle --samples 64 --duration 1 --backend cpu --json",
    ));
    assert!(
        v["worst_rms_position_error_after_first_loop_m"].is_null(),
        "{v}"
    );
}

#[cfg(unix)]
#[test]
fn output_to_a_closed_pipe_ends_quietly() {
    // `quadmppi fly --help | head -1`: the reader goes after one line. Every subcommand's
    // help is longer than a pipe holds once the reader has closed it.
    use std::io::Read;
    use std::process::{Command, Stdio};
    for args in [
        &["--help"][..],
        &["fly", "--help"],
        &["fleet", "--help"],
        &["identify", "--help"],
        &["presets"],
        &[
            "fly",
            "--duration",
            "1",
            "--samples",
            "32",
            "--backend",
            "cpu",
        ],
    ] {
        let mut child = Command::new(env!("CARGO_BIN_EXE_quadmppi"))
            .args(args)
            .env("RUST_BACKTRACE", "1")
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        drop(child.stdout.take());
        let mut stderr = String::new();
        child
            .stderr
            .take()
            .unwrap()
            .read_to_string(&mut stderr)
            .unwrap();
        let status = child.wait().unwrap();
        assert!(stderr.is_empty(), "{args:?}: {stderr}");
        assert_ne!(status.code(), Some(101), "{args:?} panicked");
    }
}

#[test]
fn identify_reads_a_flown_log_and_the_identification_scenario_tells_every_parameter() {
    // `fly --out`'s flight.csv holds the state after each step: read as a log of the state
    // before it, every command was paired with the wrong state (τ 0.041 for 0.1, no
    // damping, drag 0.052 for 0.1). Its layout is recognised and realigned.
    let dir = made_dir("identify-flown");
    run_ok(&argv_with(
        "fly --config scenarios/identification.toml --samples 512 --backend cpu --out {}",
        &[&dir],
    ));
    let (v, stderr) = run_json(&[
        "identify",
        dir.join("flight.csv").to_str().unwrap(),
        "--json",
    ]);
    assert!(stderr.is_empty(), "{stderr}");
    let paper = quadmppi::config::VehicleConfig::paper();
    let found = &v["vehicle"];
    for (key, truth, tolerance) in [
        ("mass_kg", paper.mass_kg, 0.01),
        ("linear_drag", paper.linear_drag, 0.02),
        ("rate_time_constant_s", paper.rate_time_constant_s, 0.01),
        ("rate_damping", paper.rate_damping, 0.02),
    ] {
        let got = found[key].as_f64().unwrap();
        assert!(
            (got / truth - 1.0).abs() < tolerance,
            "{key}: {got} for {truth}"
        );
    }
    assert_eq!(v["delay_steps"], 0);
    assert_eq!(v["assumed"], serde_json::json!([]), "{v}");
    assert_eq!(v["uncertain"], serde_json::json!([]), "{v}");
    assert!(
        v["sensitivity"]
            .as_array()
            .unwrap()
            .iter()
            .all(|s| s["sensitivity"].as_f64().unwrap() > 1.0),
        "{v}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
