"""fly, bench, adapters and presets give what the command line prints with --json."""

from __future__ import annotations

import json

import pytest

import quadmppi

# Fields that measure the machine rather than the flight.
TIMING = {"ms_per_step_median", "ms_per_step_p99", "wall_time_s"}


def test_fly_matches_the_cli_json(cli):
    ours = quadmppi.fly("precise-circle", duration=3, seed=5, samples=256, backend="cpu")
    out = cli("fly", "--trajectory", "precise-circle", "--duration", "3", "--seed", "5", "--samples", "256", "--backend", "cpu", "--json", "-q")
    assert out.returncode == 0, out.stderr
    theirs = json.loads(out.stdout)
    assert list(ours) == list(theirs), "the same keys in the same order"
    for key in theirs:
        if key not in TIMING:
            assert ours[key] == theirs[key], key


def test_fly_observer_keyword_turns_the_disturbance_observer_on_and_off():
    # The precise presets observe the disturbance; observer=False flies without.
    on = quadmppi.fly("precise-circle", duration=3, seed=5, samples=256, backend="cpu")
    off = quadmppi.fly("precise-circle", duration=3, seed=5, samples=256, backend="cpu", observer=False)
    assert abs(on["last_thrust_efficiency"] - 1.0) < 1e-3
    assert len(on["last_disturbance_m_s2"]) == 3
    assert "last_thrust_efficiency" not in off and "mean_disturbance_m_s2" not in off
    circle = quadmppi.fly("circle", duration=3, samples=256, backend="cpu", observer=True)
    assert "last_thrust_efficiency" in circle
    with pytest.raises(TypeError):
        quadmppi.fly("circle", duration=3, backend="cpu", observer="yes")


def test_fly_summary():
    s = quadmppi.fly("circle", duration=6, backend="cpu", seed=1, samples=300)
    assert (s["steps"], s["samples"], s["seed"], s["backend"], s["trajectory"]) == (120, 300, 1, "cpu", "circle")
    assert not s["diverged"]
    assert s["rms_position_error_after_first_loop_m"] < 0.6
    short = quadmppi.fly("circle", duration=1, backend="cpu", samples=64)
    assert short["rms_position_error_after_first_loop_m"] is None, "NaN under one loop is None, as JSON null"
    again = quadmppi.fly("circle", duration=6, backend="cpu", seed=1, samples=300)
    assert again["rms_position_error_m"] == s["rms_position_error_m"], "the same seed flies the same flight"


def test_fly_from_a_config_dict():
    cfg = quadmppi.preset_config("circle")
    cfg["reference"]["shape"] = "figure8"
    cfg["duration_s"] = 2.0
    s = quadmppi.fly(config=cfg, backend="cpu", samples=64)
    assert (s["trajectory"], s["steps"], s["scenario"]) == ("figure8", 40, "circle")


def test_bench_rows_match_the_cli_json(cli):
    rows = quadmppi.bench(backend="cpu", samples=[64, 128], iters=3)
    assert [(r["backend"], r["path"], r["samples"], r["iters"]) for r in rows] == [("cpu", "lanes", 64, 3), ("cpu", "lanes", 128, 3)]
    out = cli("bench", "--backend", "cpu", "--samples", "64", "--iters", "3", "--json", "-q")
    assert out.returncode == 0, out.stderr
    theirs = json.loads(out.stdout)[0]
    assert list(rows[0]) == list(theirs)
    assert rows[0]["ms_per_iter_median"] > 0 and rows[0]["sample_steps_per_s"] > 0


def test_bench_fleet_rows_match_the_cli_json(cli):
    rows = quadmppi.bench(backend="cpu", samples=[32], iters=2, vehicles=3)
    assert [(r["vehicles"], r["batched"]) for r in rows] == [(3, True), (3, False)]
    out = cli("bench", "--backend", "cpu", "--samples", "32", "--iters", "2", "--vehicles", "3", "--json", "-q")
    assert out.returncode == 0, out.stderr
    theirs = json.loads(out.stdout)
    assert [list(r) for r in rows] == [list(r) for r in theirs]
    assert [(r["vehicles"], r["batched"]) for r in theirs] == [(3, True), (3, False)]


def test_bench_with_scalar():
    rows = quadmppi.bench(backend="cpu", samples=32, iters=1, with_scalar=True, horizon=5)
    assert [r["path"] for r in rows] == ["lanes", "scalar"]
    assert all(r["horizon"] == 5 for r in rows)


def test_adapters_match_the_cli_json(cli):
    ours = quadmppi.adapters()
    assert set(ours) == {"adapters", "auto", "gpu"}
    assert ours["auto"]["backend"] in ("cpu", "gpu")
    out = cli("adapters", "--json")
    assert out.returncode == 0
    theirs = json.loads(out.stdout)
    assert ours["auto"] == theirs["auto"] and ours["gpu"] == theirs["gpu"]
    assert [a["name"] for a in ours["adapters"]] == [a["name"] for a in theirs["adapters"]]


def test_presets():
    assert quadmppi.presets() == [
        "circle", "figure8", "tilted-circle", "precise-circle", "precise-figure8", "precise-tilted-circle",
    ]
    for name in quadmppi.presets():
        cfg = quadmppi.preset_config(name)
        assert cfg["name"] == name
        assert quadmppi.Controller(config=cfg, backend="cpu", samples=16).scenario == name


@pytest.mark.parametrize("name", ["precise-circle"])
def test_preset_config_is_the_cli_toml(cli, name):
    import sys

    if sys.version_info < (3, 11):
        pytest.skip("tomllib is Python 3.11+")
    import tomllib

    out = cli("presets", "--toml", name)
    assert tomllib.loads(out.stdout) == quadmppi.preset_config(name)
