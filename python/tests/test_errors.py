"""Every bad input raises ValueError or TypeError with the command line's words."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

import quadmppi

PRESETS = "circle, figure8, tilted-circle, precise-circle, precise-figure8, precise-tilted-circle"

# (config dict, the same scenario file, the message after the file's "FILE:LINE: "), as
# tests/scenario_files.rs checks them for `quadmppi fly --config FILE`.
CONFIG_CASES = [
    ({"samplez": 3}, "samplez = 3\n",
     "unknown top-level key `samplez`; expected one of `name`, `duration_s`, `divergence_threshold_m`, `backend`, `model`, `cost`, `mppi`, `pid`, `observer`, `reference`, `disturbance`, `obstacles`, `limits`"),
    ({"mppi": {"sample": 3}}, "[mppi]\nsample = 3\n",
     "[mppi]: unknown key `sample`; did you mean `samples`?"),
    ({"mppi": {"samples": "500"}}, "[mppi]\nsamples = \"500\"\n",
     "mppi.samples must be a whole number (got the string \"500\")"),
    ({"mppi": {"samples": -3}}, "[mppi]\nsamples = -3\n",
     "mppi.samples must be a whole number, 0 or more (got -3)"),
    ({"mppi": {"samples": 0}}, "[mppi]\nsamples = 0\n",
     "mppi.samples must be in 1..=67108864 (got 0)"),
    ({"mppi": {"lambda": "small"}}, "[mppi]\nlambda = \"small\"\n",
     "mppi.lambda must be a positive number or \"auto\" (got the string \"small\")"),
    ({"mppi": {"noise_correlation": 1.0}}, "[mppi]\nnoise_correlation = 1.0\n",
     "mppi.noise_correlation must be in [0, 1) (got 1)"),
    ({"mppi": {"noise_sigma": [1.0, 2.0, 3.0]}}, "[mppi]\nnoise_sigma = [1.0, 2.0, 3.0]\n",
     "mppi.noise_sigma must hold 4 values (got 3)"),
    ({"reference": {"after_end": "stop"}}, "[reference]\nafter_end = \"stop\"\n",
     "reference.after_end must be `continue` or `hold` (got `stop`)"),
    ({"reference": {"shape": "square"}}, "[reference]\nshape = \"square\"\n",
     "reference.shape must be one of `circle`, `figure8`, `tilted-circle`, `line` (got `square`)"),
    ({"cost": {"vehicle_radius_m": True}}, "[cost]\nvehicle_radius_m = true\n",
     "cost.vehicle_radius_m must be a number (got true)"),
    ({"obstacles": [{"kind": "sphere", "position_m": [0.0, 0.0, "up"], "radius_m": 1.0}]},
     "[[obstacles]]\nkind = \"sphere\"\nposition_m = [0.0, 0.0, \"up\"]\nradius_m = 1.0\n",
     "obstacles[0].position_m: each value must be a number (got the string \"up\")"),
    ({"model": 3}, "model = 3\n", "model must be a table (got 3)"),
    ({"duration_s": math.nan}, "duration_s = nan\n", "duration_s must be a positive finite number (got NaN)"),
    ({"model": {"thrust_min_n": 5.0, "thrust_max_n": 4.0}}, "[model]\nthrust_min_n = 5.0\nthrust_max_n = 4.0\n",
     "model.thrust_max_n must exceed model.thrust_min_n (4 <= 5)"),
    ({"backend": "tpu"}, "backend = \"tpu\"\n", "backend must be one of `auto`, `cpu`, `gpu` (got `tpu`; did you mean `cpu`?)"),
    ({"pid": {"integral_limit": -5.0}}, "[pid]\nintegral_limit = -5.0\n",
     "pid.integral_limit must be a non-negative finite number (got -5)"),
    ({"disturbance": {"delay_steps": 500}}, "[disturbance]\ndelay_steps = 500\n",
     "disturbance.delay_steps must be at most 100 (got 500)"),
]


def raises(kind, message, call, *args, **kwargs):
    """Calls and checks the exception's type and its whole message."""
    with pytest.raises(kind) as e:
        call(*args, **kwargs)
    assert str(e.value) == message
    return e


@pytest.mark.parametrize("config,toml_text,message", CONFIG_CASES, ids=[c[1].split("\n")[-2] for c in CONFIG_CASES])
def test_config_dict_is_refused_as_a_scenario_file_is(config, toml_text, message):
    raises(ValueError, f"config: {message}", quadmppi.Controller, config=config, backend="cpu")
    raises(ValueError, f"config: {message}", quadmppi.fly, config=config, backend="cpu", duration=0.05)


def test_config_messages_are_the_cli_messages(cli, tmp_path):
    for i, (config, toml_text, _) in enumerate(CONFIG_CASES):
        path = tmp_path / f"bad{i}.toml"
        path.write_text(toml_text)
        out = cli("fly", "--config", str(path), "--duration", "0.05", "--backend", "cpu", "-q")
        assert out.returncode == 2, out.stderr
        cli_message = re.sub(r"^error: .*?\.toml:\d+: ", "", out.stderr.strip())
        with pytest.raises(ValueError) as e:
            quadmppi.Controller(config=config, backend="cpu")
        assert str(e.value) == f"config: {cli_message}"
        # A file is refused as the CLI refuses it, "FILE:LINE: message".
        with pytest.raises(ValueError) as e:
            quadmppi.Controller(toml=path, backend="cpu")
        assert f"error: {e.value}" == out.stderr.strip()


def test_toml_file_errors_name_the_file_and_line(tmp_path):
    path = tmp_path / "course.toml"
    path.write_text("name = \"x\"\n[mppi]\nhorizon = 20\nsamples = 0\n")
    raises(ValueError, f"{path}:4: mppi.samples must be in 1..=67108864 (got 0)", quadmppi.Controller, toml=path)
    missing = tmp_path / "missing.toml"
    with pytest.raises(ValueError, match=re.escape(f"{missing}: cannot read: ")):
        quadmppi.fly(toml=str(missing))


def test_unknown_preset_and_backend():
    raises(ValueError, f"invalid value 'square' for preset [possible values: {PRESETS}]", quadmppi.Controller, "square")
    raises(
        ValueError,
        f"invalid value 'circel' for preset [possible values: {PRESETS}]; tip: a similar value exists: 'circle'",
        quadmppi.fly,
        "circel",
    )
    raises(ValueError, f"invalid value 'square' for preset [possible values: {PRESETS}]", quadmppi.preset_config, "square")
    raises(
        ValueError,
        "invalid value 'tpu' for backend [possible values: auto, cpu, gpu]; tip: a similar value exists: 'gpu'",
        quadmppi.Controller,
        backend="tpu",
    )
    raises(ValueError, "invalid value 'vulkan' for backend [possible values: auto, cpu, gpu]", quadmppi.fly, backend="vulkan")
    raises(
        ValueError,
        "invalid value 'tpu' for backend [possible values: auto, cpu, gpu, all]; tip: a similar value exists: 'gpu'",
        quadmppi.bench,
        backend="tpu",
    )
    raises(TypeError, "preset must be a preset's name (a str); pass a dict as config=", quadmppi.Controller, {"mppi": {}})
    raises(TypeError, "backend must be a str (got int)", quadmppi.Controller, backend=1)


def test_bench_takes_auto_as_every_other_call_does():
    rows = quadmppi.bench(backend="auto", samples=[32], iters=1)
    assert len(rows) == 1 and rows[0]["samples"] == 32, rows


def test_cli_words_the_same_flags_the_same_way(cli):
    """The keyword arguments' messages are clap's for the flag, the flag's name aside."""
    pairs = [
        (["fly", "--trajectory", "square"], lambda: quadmppi.fly("square")),
        (["fly", "--trajectory", "circel"], lambda: quadmppi.fly("circel")),
        (["fly", "--backend", "tpu"], lambda: quadmppi.fly(backend="tpu")),
        (["fly", "--samples", "0"], lambda: quadmppi.fly(samples=0)),
        (["fly", "--horizon", "257"], lambda: quadmppi.fly(horizon=257)),
        (["fly", "--duration", "-5"], lambda: quadmppi.fly(duration=-5)),
        (["fly", "--seed", "-1"], lambda: quadmppi.fly(seed=-1)),
        (["fly", "--backend", "cpuu"], lambda: quadmppi.fly(backend="cpuu")),
        (["fly", "--trajectory", "precise"], lambda: quadmppi.fly("precise")),
    ]
    flag = re.compile(r"'--[a-z-]+ <[A-Z|a-z]+>'")
    for args, call in pairs:
        out = cli(*args)
        assert out.returncode == 2
        with pytest.raises(ValueError) as e:
            call()
        name = args[1].lstrip("-").replace("trajectory", "preset")
        assert flag.sub(name, out.stderr.strip()) == f"error: {e.value}", args


def test_keyword_values_out_of_range():
    raises(ValueError, "invalid value '0' for samples: 0 is not in 1..=67108864", quadmppi.Controller, samples=0)
    raises(ValueError, "invalid value '-3' for samples: -3 is not in 1..=67108864", quadmppi.fly, samples=-3)
    raises(ValueError, "invalid value '257' for horizon: 257 is not in 1..=256", quadmppi.Controller, horizon=257)
    raises(ValueError, "invalid value '-1' for seed: -1 is not an integer in 0..=18446744073709551615", quadmppi.Controller, seed=-1)
    raises(ValueError, f"invalid value '{2**64}' for seed: 18446744073709551616 is not an integer in 0..=18446744073709551615", quadmppi.fly, seed=2**64)
    raises(ValueError, "invalid value '-5' for duration: must be a positive finite number (got -5)", quadmppi.fly, duration=-5)
    raises(ValueError, "invalid value 'nan' for duration: must be a positive finite number (got nan)", quadmppi.fly, duration=math.nan)
    raises(TypeError, "samples must be an int (got float)", quadmppi.Controller, samples=500.0)
    raises(TypeError, "samples must be an int (got bool)", quadmppi.Controller, samples=True)
    raises(ValueError, "invalid value '0' for samples: 0 is not in 1..=67108864", quadmppi.bench, samples=[500, 0])
    raises(ValueError, "invalid value '0' for iters: 0 is not in 1..=4294967295", quadmppi.bench, iters=0)
    raises(ValueError, "give one of preset, config or toml (got preset and config)", quadmppi.Controller, "circle", config={})
    raises(TypeError, "config must be a dict with a scenario file's keys (got list)", quadmppi.Controller, config=[])
    raises(
        TypeError,
        "mppi.lambda is None, which a scenario file cannot hold; leave the key out for its default",
        quadmppi.Controller,
        config={"mppi": {"lambda": None}},
    )
    raises(TypeError, "config: keys must be str (got int 3)", quadmppi.Controller, config={3: 1})


@pytest.fixture(scope="module")
def controller():
    return quadmppi.Controller("circle", backend="cpu", samples=64, seed=0)


def test_state_of_the_wrong_shape(controller):
    raises(ValueError, "state must have shape (13,) (got (12,))", controller.step, np.zeros(12), 0.0)
    raises(ValueError, "state must have shape (13,) (got (2, 13))", controller.step, np.zeros((2, 13)), 0.0)
    raises(ValueError, "state must have shape (13,) (got ())", controller.step, 1.0, 0.0)
    raises(ValueError, "state must have shape (13,) (got (14,))", controller.step, [0.0] * 14, 0.0)
    raises(TypeError, "state must be an array of floats (got str)", controller.step, "hover", 0.0)


def test_non_finite_state_and_time(controller):
    s = controller.reference_state(0.0)
    for i, name in enumerate(quadmppi.STATE_FIELDS):
        bad = s.copy()
        bad[i] = math.nan
        raises(ValueError, f"state[{i}] ({name}) must be finite (got nan)", controller.step, bad, 0.0)
    bad = s.copy()
    bad[12] = -math.inf
    raises(ValueError, "state[12] (w.z) must be finite (got -inf)", controller.step, bad, 0.0)
    raises(ValueError, "the step time must be finite (got NaN)", controller.step, s, math.nan)
    raises(ValueError, "t must be finite (got inf)", controller.reference_state, math.inf)
    assert controller.iteration == 0, "no bad call took a step"


def test_a_step_time_that_does_not_advance_is_refused():
    controller = quadmppi.Controller("circle", backend="cpu", samples=64, seed=0)
    s = controller.reference_state(0.0)
    controller.step(s, 0.05)
    raises(ValueError, "the step time must advance: t = 0 s after the last step's t = 0.05 s",
           controller.step, s, 0.0)
    raises(ValueError, "the step time must advance: t = 0.05 s after the last step's t = 0.05 s",
           controller.step, s, 0.05)
    assert controller.iteration == 1, "a refused step took no step"
    controller.step(s, 0.1)
    assert controller.iteration == 2


def test_a_quaternion_far_from_unit_norm_is_refused_and_a_near_one_normalised(controller):
    s = controller.reference_state(0.0)
    zero = s.copy()
    zero[3:7] = 0.0
    raises(ValueError, "state[3:7] (q): quaternion norm 0 is not near 1 (allowed 0.9–1.1)", controller.step, zero, 0.0)
    doubled = s.copy()
    doubled[3:7] *= 2.0
    raises(ValueError, "state[3:7] (q): quaternion norm 2 is not near 1 (allowed 0.9–1.1)", controller.step, doubled, 0.0)
    assert controller.iteration == 0, "no bad call took a step"
    fleet = quadmppi.Fleet("circle", vehicles=2, backend="cpu", samples=32)
    states = fleet.reference_states(0.0)
    states[1, 3:7] = 0.0
    raises(ValueError, "states[1, 3:7] (q): quaternion norm 0 is not near 1 (allowed 0.9–1.1)", fleet.step, states, 0.0)
    # A quaternion 5 % long flies as the unit one does.
    unit = quadmppi.Controller("circle", backend="cpu", samples=64, seed=0)
    long = quadmppi.Controller("circle", backend="cpu", samples=64, seed=0)
    scaled = s.copy()
    scaled[3:7] *= 1.05
    np.testing.assert_allclose(long.step(scaled, 0.0), unit.step(s, 0.0), rtol=1e-6, atol=1e-6)


def test_bad_references(controller):
    t = np.array([0.0, 0.5, 1.0])
    p = np.zeros((3, 3))
    raises(ValueError, "positions must have shape (3, 3), one row per time (got (3, 2))", controller.set_reference, t, np.zeros((3, 2)))
    raises(ValueError, "times must have shape (N,) (got (3, 1))", controller.set_reference, t[:, None], p)
    raises(ValueError, "yaw must have shape (3,), one row per time (got (2,))", controller.set_reference, t, p, yaw=[0.0, 0.0])
    raises(ValueError, "a path needs at least two points (got 1)", controller.set_reference, t[:1], p[:1])
    raises(ValueError, "point 2, t_s: times must increase (got 0.5 after 0.5)", controller.set_reference, [0.0, 0.5, 0.5], p)
    raises(ValueError, "point 1, t_s: a gap of 2 s after 0 s is over the 1 s allowed", controller.set_reference, [0.0, 2.0, 2.5], p)
    bad = p.copy()
    bad[1, 2] = math.nan
    raises(ValueError, "point 1, position_m: must be finite (got NaN)", controller.set_reference, t, bad)


def test_bad_obstacles(controller):
    sphere = {"kind": "sphere", "position_m": [0.0, 0.0, 4.0], "radius_m": 0.5}
    raises(
        ValueError,
        "obstacles: obstacles[0].radius_m must be a positive finite number (got 0)",
        controller.set_obstacles,
        [{**sphere, "radius_m": 0.0}],
    )
    raises(
        ValueError,
        "obstacles: obstacles[1].height_m must be a positive finite number (got 0)",
        controller.set_obstacles,
        [sphere, {**sphere, "kind": "cylinder"}],
    )
    raises(
        ValueError,
        "obstacles: obstacles[0]: unknown key `radius`; did you mean `radius_m`?",
        controller.set_obstacles,
        [{"kind": "sphere", "position_m": [0.0, 0.0, 4.0], "radius": 0.5}],
    )
    raises(ValueError, "obstacles: missing field `radius_m`", controller.set_obstacles, [{"kind": "sphere", "position_m": [0, 0, 4]}])
    raises(
        ValueError,
        "obstacles: obstacles[0].kind must be `sphere` or `cylinder` (got `cube`)",
        controller.set_obstacles,
        [{**sphere, "kind": "cube"}],
    )
    raises(ValueError, "obstacles: obstacles holds at most 64 obstacles (got 65)", controller.set_obstacles, [sphere] * 65)
    raises(ValueError, "seen_at_s must be finite (got NaN)", controller.set_obstacles, [sphere], seen_at_s=math.nan)
    raises(TypeError, "obstacles must be a list of dicts (got dict)", controller.set_obstacles, sphere)
    raises(
        TypeError,
        "obstacles[1] must be a dict with the keys of a scenario file's [[obstacles]] table (got str)",
        controller.set_obstacles,
        [sphere, "tree"],
    )


def test_a_k_the_gpu_cannot_hold(gpu_available, cli):
    if not gpu_available:
        pytest.skip("no wgpu adapter")
    k = quadmppi.MAX_SAMPLES
    with pytest.raises(ValueError) as e:
        quadmppi.Controller("circle", backend="gpu", samples=k)
    message = str(e.value)
    assert message.startswith(f"samples: K = {k} samples need "), message
    out = cli("fly", "--backend", "gpu", "--samples", str(k), "--duration", "0.05", "-q")
    assert out.returncode == 2
    assert out.stderr.strip() == f"error: --{message}"
    with pytest.raises(ValueError) as e:
        quadmppi.fly("circle", backend="gpu", samples=k, duration=0.05)
    assert str(e.value) == message
