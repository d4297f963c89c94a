"""quadmppi.Fleet: B controllers stepped in lockstep, against controllers alone."""

from __future__ import annotations

import math
import re
import threading

import numpy as np
import pytest

import quadmppi


def test_fleet_steps_every_vehicle():
    fleet = quadmppi.Fleet("circle", vehicles=3, backend="cpu", samples=128, seed=0)
    assert (len(fleet), fleet.vehicles, fleet.samples, fleet.horizon, fleet.dt) == (3, 3, 128, 20, 0.05)
    assert fleet.scenarios == ["circle#0", "circle#1", "circle#2"]
    assert fleet.stats is None
    states = fleet.reference_states(0.0)
    assert states.shape == (3, 13)
    u = fleet.step(states, 0.0)
    assert u.shape == (3, 4) and u.dtype == np.float64
    assert np.all((u[:, 0] >= 0.3) & (u[:, 0] <= 19.0))
    stats = fleet.stats
    assert len(stats) == 3 and all(isinstance(s, quadmppi.StepStats) for s in stats)
    assert all(1.0 <= s.effective_sample_size <= 128.0 for s in stats)
    assert repr(fleet) == "Fleet(vehicles=3, backend='cpu', samples=128, horizon=20, dt=0.05)"


def test_each_vehicle_computes_what_a_controller_alone_does():
    """Bit for bit on the CPU: vehicle b is a controller with seed + b, started b/B of a loop on."""
    b_count, period = 3, 5.0
    fleet = quadmppi.Fleet("circle", vehicles=b_count, spread=0.0, backend="cpu", samples=256, seed=10)
    alone = []
    for b in range(b_count):
        cfg = quadmppi.preset_config("circle")
        cfg["reference"]["phase_s"] = period * b / b_count
        alone.append(quadmppi.Controller(config=cfg, backend="cpu", samples=256, seed=10 + b))
    states = fleet.reference_states(0.0)
    for b, c in enumerate(alone):
        np.testing.assert_array_equal(states[b], c.reference_state(0.0))
    for i in range(8):
        t = i * fleet.dt
        u = fleet.step(states, t)
        for b, c in enumerate(alone):
            assert np.array_equal(u[b], c.step(states[b], t)), (i, b)
        states = fleet.reference_states(t + fleet.dt)


def test_fleet_flies_with_numpy_plants(closed_loop):
    fleet = quadmppi.Fleet("circle", vehicles=4, shapes=["circle", "figure8"], backend="cpu", seed=0)
    model = quadmppi.preset_config("circle")["model"]
    plants = [closed_loop.Plant(model, s) for s in fleet.reference_states(0.0)]
    errors = []
    for i in range(round(6.0 / fleet.dt)):
        u = fleet.step(np.stack([p.state for p in plants]), i * fleet.dt)
        for p, c in zip(plants, u):
            p.step(c)
        ref = fleet.reference_states((i + 1) * fleet.dt)
        errors.append([np.linalg.norm(p.state[0:3] - r[0:3]) for p, r in zip(plants, ref)])
    late = np.array(errors)[100:]  # after the first loop
    rms = np.sqrt(np.mean(late**2, axis=0))
    assert np.all(rms < 0.8), rms


def test_inactive_vehicles_and_batching():
    fleet = quadmppi.Fleet("circle", vehicles=2, backend="cpu", samples=64, seed=0)
    s = fleet.reference_states(0.0)
    first = fleet.step(s, 0.0)
    fleet.set_active(1, False)
    assert not fleet.is_active(1) and fleet.is_active(0)
    second = fleet.step(s, 0.05)
    np.testing.assert_array_equal(second[1], first[1])
    fleet.set_active(1, True)
    assert fleet.batched
    one_job = quadmppi.Fleet("circle", vehicles=2, backend="cpu", samples=64, seed=0)
    separate = quadmppi.Fleet("circle", vehicles=2, backend="cpu", samples=64, seed=0)
    separate.batched = False
    assert not separate.batched
    assert np.array_equal(one_job.step(s, 0.0), separate.step(s, 0.0)), "the same controls either way"


def test_per_vehicle_references_and_obstacles():
    fleet = quadmppi.Fleet("circle", vehicles=2, backend="cpu", samples=64, seed=0)
    t = np.arange(0.0, 5.01, 0.5)
    fleet.set_reference(1, t, np.tile([0.0, 0.0, 2.0], (len(t), 1)))
    np.testing.assert_allclose(fleet.reference_states(1.0)[1, 0:3], [0.0, 0.0, 2.0])
    sphere = {"kind": "sphere", "position_m": [0.0, 4.0, 4.0], "radius_m": 0.5}
    with pytest.raises(ValueError) as e:
        fleet.set_obstacles(0, [sphere])
    assert str(e.value) == (
        "vehicle 0: its 1 obstacles differ in number from the other vehicles' 0; a fleet's vehicles have as many each"
    )
    one = quadmppi.Fleet("circle", vehicles=1, backend="cpu", samples=64, seed=0)
    one.set_obstacles(0, [sphere])
    assert one.step(one.reference_states(0.0), 0.0).shape == (1, 4)


def test_fleet_errors():
    fleet = quadmppi.Fleet("circle", vehicles=3, backend="cpu", samples=32)
    s = fleet.reference_states(0.0)

    def raises(kind, message, call, *args, **kwargs):
        with pytest.raises(kind) as e:
            call(*args, **kwargs)
        assert str(e.value) == message

    raises(ValueError, "states must have shape (3, 13), one row per vehicle (got (2, 13))", fleet.step, s[:2], 0.0)
    raises(ValueError, "states must have shape (3, 13), one row per vehicle (got (13,))", fleet.step, s[0], 0.0)
    bad = s.copy()
    bad[1, 3] = math.nan
    raises(ValueError, "states[1, 3] (q.w) must be finite (got nan)", fleet.step, bad, 0.0)
    raises(ValueError, "vehicle 0: the step time must be finite (got NaN)", fleet.step, s, math.nan)
    raises(IndexError, "vehicle 3 is not in this fleet of 3 (0..3)", fleet.set_active, 3, False)
    raises(IndexError, "vehicle -1 is not in this fleet of 3 (0..3)", fleet.is_active, -1)
    raises(ValueError, "invalid value '0' for vehicles: 0 is not in 1..=4096", quadmppi.Fleet, vehicles=0)
    raises(ValueError, "invalid value '-1' for spread: must be a non-negative finite number (got -1)", quadmppi.Fleet, spread=-1)
    raises(
        ValueError,
        "invalid value 'square' for shapes [possible values: circle, figure8, tilted-circle, line]",
        quadmppi.Fleet,
        shapes=["circle", "square"],
    )
    raises(TypeError, "shapes must be a list of shape names (got str)", quadmppi.Fleet, shapes="circle")
    raises(ValueError, "config: mppi.samples must be in 1..=67108864 (got 0)", quadmppi.Fleet, config={"mppi": {"samples": 0}})
    assert fleet.stats is None, "no bad call stepped the fleet"


def test_fleet_flags_are_worded_as_the_cli_words_them(cli):
    flag = re.compile(r"'--[a-z-]+ <[A-Z|a-z]+>'")
    pairs = [
        (["fleet", "--vehicles", "0"], lambda: quadmppi.Fleet(vehicles=0)),
        (["fleet", "--vehicles", "5000"], lambda: quadmppi.Fleet(vehicles=5000)),
        (["fleet", "--spread", "-1"], lambda: quadmppi.Fleet(spread=-1)),
        (["fleet", "--shapes", "square"], lambda: quadmppi.Fleet(shapes=["square"])),
    ]
    for args, call in pairs:
        out = cli(*args)
        assert out.returncode == 2, out.stderr
        with pytest.raises(ValueError) as e:
            call()
        assert flag.sub(args[1].lstrip("-"), out.stderr.strip()) == f"error: {e.value}", args


def test_fleet_releases_the_gil_and_takes_turns():
    fleet = quadmppi.Fleet("circle", vehicles=2, backend="cpu", samples=1 << 16, seed=0)
    s = fleet.reference_states(0.0)
    errors = []

    clock, times = threading.Lock(), iter(range(8))

    def worker():
        try:
            for _ in range(4):
                with clock:
                    t = next(times) * fleet.dt
                try:
                    assert fleet.step(s, t).shape == (2, 4)
                except ValueError as e:
                    # The other thread stepped a later time first: refused, as it must be.
                    assert "the step time must advance: " in str(e), e
        except Exception as e:  # noqa: BLE001
            errors.append(e)

    threads = [threading.Thread(target=worker) for _ in range(2)]
    for t in threads:
        t.start()
    ticks = 0
    while any(t.is_alive() for t in threads):
        ticks += 1
    for t in threads:
        t.join()
    assert not errors
    assert ticks > 1000, "the main thread ran while the fleet stepped"
