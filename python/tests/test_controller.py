"""The controller's step, its statistics, its properties and the state layout."""

from __future__ import annotations

import numpy as np
import pytest

import quadmppi


@pytest.fixture(scope="module")
def ctrl():
    return quadmppi.Controller("circle", backend="cpu", samples=256, seed=0)


def test_layout_constants():
    assert quadmppi.NX == 13 and quadmppi.NU == 4
    assert quadmppi.STATE_FIELDS == (
        "p.x", "p.y", "p.z", "q.w", "q.x", "q.y", "q.z", "v.x", "v.y", "v.z", "w.x", "w.y", "w.z",
    )
    assert quadmppi.CONTROL_FIELDS == ("thrust_n", "wx", "wy", "wz")


def test_reference_state_is_in_the_documented_layout(ctrl):
    s = ctrl.reference_state(0.0)
    assert s.shape == (13,) and s.dtype == np.float64
    # The circle: radius 4 m around the origin at 4 m altitude, counter-clockwise, T = 5 s.
    np.testing.assert_allclose(s[0:3], [4.0, 0.0, 4.0], atol=1e-12)
    assert abs(np.linalg.norm(s[3:7]) - 1.0) < 1e-12, "a unit quaternion, w first"
    # Level and yawed along the velocity (+y): 90 degrees about z, q = (cos 45, 0, 0, sin 45).
    np.testing.assert_allclose(s[3:7], [np.sqrt(0.5), 0.0, 0.0, np.sqrt(0.5)], atol=1e-9)
    np.testing.assert_allclose(s[7:10], [0.0, 2 * np.pi * 4 / 5, 0.0], atol=1e-9)
    np.testing.assert_allclose(s[10:13], [0.0, 0.0, 2 * np.pi / 5], atol=1e-9)


def test_step_returns_thrust_and_rates_and_stats(ctrl):
    assert ctrl.stats is None or ctrl.iteration > 0
    s = ctrl.reference_state(0.0)
    u = ctrl.step(s, 0.0)
    assert u.shape == (4,) and u.dtype == np.float64
    hover = 1.21 * 9.81
    assert 0.3 <= u[0] <= 19.0 and abs(u[0] - hover) < 6.0, u
    assert np.all(np.abs(u[1:]) <= 5.0)
    st = ctrl.stats
    assert isinstance(st, quadmppi.StepStats)
    assert 1.0 <= st.effective_sample_size <= 256.0
    assert np.isfinite(st.min_cost) and st.temperature > 0.0
    assert st.nonfinite_samples == 0 and st.collided_samples == 0
    assert not (st.kept_previous_nominal or st.recovered or st.safe_action)
    assert st.step_ms > 0.0
    d = st.to_dict()
    assert set(d) == {
        "min_cost", "effective_sample_size", "temperature", "nonfinite_samples",
        "collided_samples", "kept_previous_nominal", "recovered", "safe_action", "pid_thrust_n", "step_ms",
        "passes", "disturbance_m_s2", "thrust_efficiency",
    }
    # The paper's circle: one pass a step, no observer.
    assert st.passes == 1 and d["passes"] == 1
    assert st.disturbance_m_s2 == [0.0, 0.0, 0.0] and st.thrust_efficiency == 1.0
    assert "StepStats(min_cost=" in repr(st)


def test_a_precise_controller_warm_starts_then_runs_two_passes_a_step():
    c = quadmppi.Controller("precise-circle", backend="cpu", samples=256, seed=0)
    s = c.reference_state(0.0)
    c.step(s, 0.0)
    assert c.stats.passes == 50
    c.step(c.reference_state(0.05), 0.05)
    assert c.stats.passes == 2
    # The observer is on: its efficiency is estimated (near 1 for the exact model).
    assert abs(c.stats.thrust_efficiency - 1.0) < 0.05


def test_lists_and_float32_are_states_too(ctrl):
    s = ctrl.reference_state(0.05)
    forms = (list(s), tuple(s), s.astype(np.float32), s[::1].copy(order="F"), np.stack([s, s])[:, :][0])
    for i, form in enumerate(forms):
        assert ctrl.step(form, 0.05 * (i + 1)).shape == (4,)


def test_same_seed_same_controls():
    a = quadmppi.Controller("circle", backend="cpu", samples=128, seed=7)
    b = quadmppi.Controller("circle", backend="cpu", samples=128, seed=7)
    c = quadmppi.Controller("circle", backend="cpu", samples=128, seed=8)
    s = a.reference_state(0.0)
    ua, ub, uc = a.step(s, 0.0), b.step(s, 0.0), c.step(s, 0.0)
    assert np.array_equal(ua, ub)
    assert not np.array_equal(ua, uc)


def test_properties_and_repr():
    c = quadmppi.Controller("precise-circle", backend="cpu", samples=512, horizon=15)
    assert (c.samples, c.horizon, c.dt, c.backend, c.scenario) == (512, 15, 0.05, "cpu", "precise-circle")
    assert c.duration == 400.0
    assert c.nominal.shape == (15, 4)
    np.testing.assert_allclose(c.nominal[:, 0], 1.21 * 9.81, rtol=1e-6)
    assert repr(c) == "Controller(scenario='precise-circle', backend='cpu', samples=512, horizon=15, dt=0.05)"
    assert c.iteration == 0
    c.step(c.reference_state(0.0), 0.0)
    assert c.iteration == 1


def test_config_dict_and_toml_file(tmp_path):
    cfg = quadmppi.preset_config("precise-circle")
    assert cfg["name"] == "precise-circle" and cfg["mppi"]["samples"] == 4096
    cfg["mppi"]["samples"] = 300
    c = quadmppi.Controller(config=cfg, backend="cpu")
    assert (c.samples, c.scenario) == (300, "precise-circle")
    unnamed = quadmppi.Controller(config={"mppi": {"samples": 64}}, backend="cpu")
    assert (unnamed.samples, unnamed.scenario) == (64, "config")
    path = tmp_path / "my-course.toml"
    path.write_text("[mppi]\nsamples = 96\n")
    f = quadmppi.Controller(toml=path, backend="cpu", samples=80)
    assert (f.samples, f.scenario) == (80, "my-course"), "the keyword overrides the file"
    # numpy values in a config are their Python values.
    g = quadmppi.Controller(config={"mppi": {"samples": np.int64(32), "noise_sigma": np.array([1.0, 0.5, 0.5, 0.4])}}, backend="cpu")
    assert g.samples == 32


def test_auto_backend_without_a_hardware_gpu_is_the_cpu():
    report = quadmppi.adapters()
    c = quadmppi.Controller("circle", samples=64)
    assert c.backend == report["auto"]["backend"]


def test_a_rate_keeps_the_look_ahead_and_is_refused_when_out_of_range():
    c = quadmppi.Controller("precise-circle", backend="cpu", samples=64, rate=100)
    assert c.dt == pytest.approx(0.01) and c.horizon == 26
    s = quadmppi.fly("precise-circle", backend="cpu", samples=64, duration=0.5, rate=50)
    assert s["control_period_s"] == pytest.approx(0.02)
    assert s["look_ahead_s"] == pytest.approx(1.0) and s["steps"] == 25
    # The rate first, then the rest: 30 steps of 0.02 s.
    f = quadmppi.Fleet("precise-circle", vehicles=2, backend="cpu", samples=32, rate=50, horizon=30)
    assert f.horizon == 30
    with pytest.raises(ValueError, match=r"^rate must be in \(0, 1000\] Hz \(got 2000\)$"):
        quadmppi.Controller("circle", backend="cpu", rate=2000)
    with pytest.raises(ValueError, match="invalid value .0. for rate: must be a positive finite number"):
        quadmppi.fly("circle", backend="cpu", rate=0)
