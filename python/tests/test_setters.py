"""set_reference and set_obstacles change what the controller does."""

from __future__ import annotations

import numpy as np

import quadmppi


def fly_numpy(closed_loop, ctrl, seconds, state=None):
    """Flies `ctrl` with the example's numpy plant; the positions after each step."""
    plant = closed_loop.Plant(quadmppi.preset_config("circle")["model"], ctrl.reference_state(0.0) if state is None else state)
    path = []
    for i in range(round(seconds / ctrl.dt)):
        plant.step(ctrl.step(plant.state, i * ctrl.dt))
        path.append(plant.state[0:3].copy())
    return np.array(path)


def test_set_reference_flies_to_a_users_point(closed_loop):
    ctrl = quadmppi.Controller("circle", backend="cpu", samples=500, seed=0)
    target = np.array([1.0, -2.0, 3.0])
    times = np.arange(0.0, 10.01, 0.5)
    ctrl.set_reference(times, np.tile(target, (len(times), 1)), yaw=np.zeros(len(times)))
    ref = ctrl.reference_state(3.0)
    np.testing.assert_allclose(ref[0:3], target)
    np.testing.assert_allclose(ref[3:7], [1.0, 0.0, 0.0, 0.0], atol=1e-12)
    start = np.zeros(13)
    start[0:3] = [0.0, -2.0, 3.0]
    start[3] = 1.0
    path = fly_numpy(closed_loop, ctrl, 6.0, start)
    assert np.linalg.norm(path[-1] - target) < 0.15, path[-1]
    # The circle's controller, left alone, would have flown elsewhere.
    other = quadmppi.Controller("circle", backend="cpu", samples=500, seed=0)
    assert np.linalg.norm(fly_numpy(closed_loop, other, 6.0, start)[-1] - target) > 1.0


def test_set_reference_with_velocities_and_a_moving_path():
    ctrl = quadmppi.Controller("circle", backend="cpu", samples=64, seed=0)
    t = np.linspace(0.0, 4.0, 9)
    p = np.stack([t, np.zeros_like(t), np.full_like(t, 2.0)], axis=1)
    v = np.tile([1.0, 0.0, 0.0], (len(t), 1))
    ctrl.set_reference(t, p, velocities=v)
    s = ctrl.reference_state(1.25)
    np.testing.assert_allclose(s[0:3], [1.25, 0.0, 2.0], atol=1e-9)
    np.testing.assert_allclose(s[7:10], [1.0, 0.0, 0.0], atol=1e-9)
    # Past the last point the reference holds it.
    np.testing.assert_allclose(ctrl.reference_state(9.0)[0:3], [4.0, 0.0, 2.0], atol=1e-9)


def test_obstacles_change_the_control_and_the_path(closed_loop):
    probe = quadmppi.Controller("circle", backend="cpu", samples=500, seed=3)
    # A sphere on the circle a quarter loop ahead, where the vehicle will be at t = 1.25 s.
    centre = probe.reference_state(1.25)[0:3]
    sphere = {"kind": "sphere", "position_m": centre.tolist(), "radius_m": 0.6}

    free = quadmppi.Controller("circle", backend="cpu", samples=500, seed=3)
    blocked = quadmppi.Controller("circle", backend="cpu", samples=500, seed=3)
    blocked.set_obstacles([sphere])
    s = free.reference_state(0.0)
    # The horizon (1 s) already sees the sphere 1.25 s ahead at t = 0.5 s.
    for i in range(10):
        uf, ub = free.step(s, i * 0.05), blocked.step(s, i * 0.05)
    assert not np.array_equal(uf, ub), "the obstacle changes the control"

    def clearance(ctrl):
        path = fly_numpy(closed_loop, ctrl, 2.5)
        return float(np.min(np.linalg.norm(path - centre, axis=1)))

    free = quadmppi.Controller("circle", backend="cpu", samples=500, seed=3)
    blocked = quadmppi.Controller("circle", backend="cpu", samples=500, seed=3)
    blocked.set_obstacles([sphere])
    free_clearance, blocked_clearance = clearance(free), clearance(blocked)
    assert free_clearance < 0.6, f"without it the path runs through the sphere ({free_clearance:.2f} m from its centre)"
    assert blocked_clearance > 0.6 + 0.25, f"with it the vehicle, 0.25 m in radius, flies around ({blocked_clearance:.2f} m)"

    # An empty list removes it again: the controls are those of the free controller.
    a = quadmppi.Controller("circle", backend="cpu", samples=500, seed=3)
    b = quadmppi.Controller("circle", backend="cpu", samples=500, seed=3)
    b.set_obstacles([sphere])
    b.set_obstacles([])
    for i in range(10):
        assert np.array_equal(a.step(s, i * 0.05), b.step(s, i * 0.05))


def test_a_moving_obstacle_is_where_it_was_seen_plus_its_motion():
    probe = quadmppi.Controller("circle", backend="cpu", samples=256, seed=0)
    centre = probe.reference_state(0.5)[0:3]
    rise = np.array([0.0, 0.0, 0.5])
    # One sphere rising at 0.5 m/s, given as seen at t = 0 and as seen at t = 2 s.
    at_0 = {"kind": "sphere", "position_m": centre.tolist(), "velocity_m_s": rise.tolist(), "radius_m": 0.5}
    at_2 = {**at_0, "position_m": (centre + 2.0 * rise).tolist()}
    still = {"kind": "sphere", "position_m": centre.tolist(), "radius_m": 0.5}
    a, b, c = (quadmppi.Controller("circle", backend="cpu", samples=256, seed=0) for _ in range(3))
    a.set_obstacles([at_0])
    b.set_obstacles([at_2], seen_at_s=2.0)
    c.set_obstacles([still])
    s = probe.reference_state(0.0)
    for i in range(6):
        ua, ub, uc = (x.step(s, i * 0.05) for x in (a, b, c))
        np.testing.assert_allclose(ua, ub, rtol=1e-5, atol=1e-5)
    assert not np.allclose(ua, uc), "the rising sphere is not the still one"
    cyl = quadmppi.Controller("circle", backend="cpu", samples=256, seed=0)
    cyl.set_obstacles([{"kind": "cylinder", "position_m": [centre[0], centre[1], 0.0], "radius_m": 0.4, "height_m": 6.0}])
    assert cyl.step(s, 0.0).shape == (4,)
