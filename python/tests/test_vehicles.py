"""Vehicle blocks, states built with a named quaternion order, and quadmppi on RotorPy."""

from __future__ import annotations

import math
import os
import warnings

import numpy as np
import pytest

import quadmppi
from conftest import REPO, load_example

VEHICLES = REPO / "vehicles"


def test_state_takes_the_quaternion_order_by_name():
    yaw = 0.7
    xyzw = [0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)]
    s = quadmppi.state([1, 2, 3], xyzw, [0.5, 0, 0], [0, 0, 0.1], quat="xyzw")
    assert s.shape == (13,)
    np.testing.assert_allclose(s[3:7], [math.cos(yaw / 2), 0, 0, math.sin(yaw / 2)])
    np.testing.assert_allclose(s[[0, 1, 2, 7, 12]], [1, 2, 3, 0.5, 0.1])
    wxyz = quadmppi.state([1, 2, 3], [math.cos(yaw / 2), 0, 0, math.sin(yaw / 2)], quat="wxyz")
    np.testing.assert_allclose(wxyz[3:7], s[3:7])
    # A near-unit quaternion is normalised.
    np.testing.assert_allclose(quadmppi.state([0, 0, 0], [1.05, 0, 0, 0], quat="wxyz")[3:7], [1, 0, 0, 0])


def test_state_refuses_an_unnamed_or_ambiguous_order_and_bad_parts():
    with pytest.raises(TypeError, match="quat"):
        quadmppi.state([0, 0, 0], [1, 0, 0, 0])
    for order in ("xyz", "WXYZ", None, "scalar-first"):
        with pytest.raises(ValueError) as e:
            quadmppi.state([0, 0, 0], [1, 0, 0, 0], quat=order)
        assert str(e.value) == (
            "quat must be 'wxyz' (scalar first, quadmppi's) or 'xyzw' (scalar last: RotorPy, SciPy, ROS) "
            f"(got {order!r})"
        )
    with pytest.raises(ValueError, match=r"^position must have shape \(3,\) \(got \(2,\)\)$"):
        quadmppi.state([0, 0], [1, 0, 0, 0], quat="wxyz")
    with pytest.raises(ValueError, match=r"^velocity must be finite \(got \[nan, 0.0, 0.0\]\)$"):
        quadmppi.state([0, 0, 0], [1, 0, 0, 0], [math.nan, 0, 0], quat="wxyz")
    with pytest.raises(ValueError, match=r"^quaternion norm 0 is not near 1 \(allowed 0.9-1.1\)$"):
        quadmppi.state([0, 0, 0], [0, 0, 0, 0], quat="xyzw")


def test_vehicle_reads_a_file_and_checks_a_dict():
    v = quadmppi.vehicle(VEHICLES / "hummingbird.toml")
    assert v["name"] == "hummingbird" and v["mass_kg"] == 0.5 and v["rate_time_constant_s"] == 1.0
    assert quadmppi.vehicle(v) == v
    assert v["thrust_time_constant_s"] == 0.005 and v["body_drag"] == [0.0, 0.0, 0.212]
    with pytest.raises(ValueError) as e:
        quadmppi.vehicle({**v, "body_drag": [0.1, 0.1, -0.2]})
    assert str(e.value) == "vehicle: vehicle.body_drag[2] must be a non-negative finite number (got -0.2)"
    assert quadmppi.vehicle(str(VEHICLES / "paper.toml"))["mass_kg"] == 1.21
    with pytest.raises(ValueError) as e:
        quadmppi.vehicle({**v, "mass_kg": -1.0})
    assert str(e.value) == "vehicle: vehicle.mass_kg must be a positive finite number (got -1)"
    with pytest.raises(ValueError) as e:
        quadmppi.vehicle({**v, "motor_lag_s": 0.01})
    assert str(e.value).startswith("vehicle: [vehicle]: unknown key `motor_lag_s`; expected one of `name`, `mass_kg`")
    with pytest.raises(ValueError, match="^vehicle: .*missing.toml: cannot read"):
        quadmppi.vehicle(VEHICLES / "missing.toml")
    with pytest.raises(TypeError) as e:
        quadmppi.vehicle(3)
    assert str(e.value) == "vehicle must be a dict with a vehicle file's keys or a vehicle file's path (got int)"


def test_a_controller_takes_a_vehicle_before_its_rate():
    crazyflie = VEHICLES / "crazyflie.toml"
    c = quadmppi.Controller("precise-circle", backend="cpu", samples=64, rate=100, vehicle=crazyflie)
    assert c.dt == pytest.approx(0.01) and c.horizon == 26
    u = c.step(c.reference_state(0.0), 0.0)
    # A 30 g vehicle hovers on 0.29 N.
    assert 0.0 <= u[0] <= 0.575
    paper = quadmppi.Controller("precise-circle", backend="cpu", samples=64, seed=3)
    same = quadmppi.Controller("precise-circle", backend="cpu", samples=64, seed=3, vehicle=VEHICLES / "paper.toml")
    x = paper.reference_state(0.0)
    np.testing.assert_array_equal(paper.step(x, 0.0), same.step(x, 0.0))
    fleet = quadmppi.Fleet("precise-circle", vehicles=2, backend="cpu", samples=64, rate=100, vehicle=crazyflie)
    assert fleet.dt == pytest.approx(0.01) and fleet.horizon == 26
    controls = fleet.step(fleet.reference_states(0.0), 0.0)
    assert controls.shape == (2, 4) and np.all(controls[:, 0] <= 0.575)
    summary = quadmppi.fly("precise-circle", duration=0.2, samples=64, backend="cpu", vehicle=crazyflie, rate=100)
    assert summary["steps"] == 20 and summary["control_period_s"] == pytest.approx(0.01)


def _rotorpy():
    if os.environ.get("QUADMPPI_REQUIRE_ROTORPY") == "1":
        import rotorpy  # noqa: F401  (python/test.sh installs it: its absence is a failure)
    else:
        pytest.importorskip("rotorpy", reason="RotorPy is not installed (python/test.sh installs rotorpy==3.0.0)")
    return load_example("rotorpy_flight")


# Bounds from these flights as the test flies them (K = 1024, seed 0, the RMS after 3 s;
# 2026-12-17, measured below), with a margin of about 1.5x. RotorPy's SE3Control flies
# the crazyflie through cmd_motor_speeds: through cmd_ctbr it diverges at any rate.
@pytest.mark.parametrize(
    "vehicle, duration, rms_bound, rate_bound, thrust_bound",
    [
        # measured: RMS 0.0199 m, |dw| 0.587 rad/s, |dF| 0.086 N; SE3 (cmd_ctbr) 0.118 m
        ("hummingbird", 8.0, 0.030, 0.88, 0.13),
        # measured: RMS 0.0066 m, |dw| 0.028 rad/s, |dF| 0.004 N; SE3 (motor speeds) 0.068 m
        ("crazyflie", 6.0, 0.010, 0.042, 0.006),
    ],
)
def test_quadmppi_flies_rotorpy_and_beats_its_se3_controller(vehicle, duration, rms_bound, rate_bound, thrust_bound):
    rf = _rotorpy()
    ours = rf.fly(vehicle, "quadmppi", duration=duration, settle=3.0, samples=1024, seed=0)
    se3 = rf.fly(vehicle, "se3" if vehicle == "hummingbird" else "se3-motors", duration=duration, settle=3.0)
    print(ours.row())
    print(se3.row())
    assert not ours.diverged
    assert ours.rms_m < rms_bound
    assert ours.rate_change_rad_s < rate_bound
    assert ours.thrust_change_n < thrust_bound
    assert se3.rms_m > 4.0 * ours.rms_m


def test_identify_finds_rotorpy_s_hummingbird_from_a_logged_flight(tmp_path):
    rf = _rotorpy()
    log = tmp_path / "hummingbird-log.csv"
    rf.fly("hummingbird", "quadmppi", duration=15.0, samples=512, seed=0, log=str(log))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        found = quadmppi.identify(log)
    # Each parameter the log hardly tells is named, and warned of as the CLI does.
    assert [str(w.message) for w in caught if w.category is RuntimeWarning] == found["uncertain"], found
    assert {s["parameter"] for s in found["sensitivity"]} >= {"mass_kg", "linear_drag", "rate_time_constant_s", "rate_damping"}
    v = found["vehicle"]
    assert v["name"] == "hummingbird-log"
    # RotorPy's hummingbird weighs 0.5 kg; 60 s gave 0.4985 kg (docs/vehicles.md).
    assert abs(v["mass_kg"] / 0.5 - 1.0) < 0.05, found
    assert found["prediction_error_1s_m"] < found["base_prediction_error_1s_m"] / 3.0, found
    # A level circle hardly moves along the thrust: its drag there is assumed, and said.
    assert any(a.startswith("body_drag[2]: the log hardly moves along the body z axis") for a in found["assumed"]), found
    # The identified vehicle flies: it is a vehicle block a controller takes.
    c = quadmppi.Controller("precise-circle", backend="cpu", samples=64, vehicle=v, rate=50)
    assert c.dt == pytest.approx(0.02)
    # The same log with a 0.1 N thrust: below the default base's (the paper's) 0.3 N.
    header, *rows = log.read_text().splitlines()
    thrust = header.split(",").index("thrust_n")
    light_rows = []
    for row in rows:
        cells = row.split(",")
        cells[thrust] = "0.1"
        light_rows.append(",".join(cells))
    light = tmp_path / "light.csv"
    light.write_text("\n".join([header, *light_rows]) + "\n")
    with pytest.raises(ValueError, match=r"thrust commands lie outside the base vehicle's thrust range \[0.3, 19\] N.*in Python `vehicle=`"):
        quadmppi.identify(light)
    with pytest.raises(ValueError, match=r"no column `py`"):
        bad = tmp_path / "bad.csv"
        bad.write_text("t_s,px\n0,0\n")
        quadmppi.identify(bad)
