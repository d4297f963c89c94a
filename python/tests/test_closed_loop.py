"""The example's numpy plant, flown by the controller, against the Rust harness's flight."""

from __future__ import annotations

import math


def test_numpy_plant_flies_as_the_rust_plant(closed_loop):
    import quadmppi

    ours = closed_loop.fly("precise-circle", duration=8.0, seed=0, samples=1024, backend="cpu")
    rust = quadmppi.fly("precise-circle", duration=8.0, seed=0, samples=1024, backend="cpu")
    assert ours["steps"] == rust["steps"] == 160
    # The same model in float64; only the order of the arithmetic differs.
    assert math.isclose(ours["rms_position_error_m"], rust["rms_position_error_m"], rel_tol=0.05)
    assert math.isclose(
        ours["rms_position_error_after_first_loop_m"], rust["rms_position_error_after_first_loop_m"], rel_tol=0.05
    )
    assert math.isclose(ours["max_position_error_m"], rust["max_position_error_m"], rel_tol=0.05)


def test_precise_circle_error_bound(closed_loop):
    r = closed_loop.fly("precise-circle", duration=10.0, seed=1, samples=2048, backend="cpu")
    assert r["steps"] == 200
    assert r["rms_position_error_after_first_loop_m"] < 0.05, r
    assert r["mean_step_ms"] > 0.0


def test_faithful_circle_error_bound(closed_loop):
    r = closed_loop.fly("circle", duration=10.0, seed=0, backend="cpu")
    assert r["samples"] == 500
    assert r["rms_position_error_after_first_loop_m"] < 0.5, r
