"""The GIL is released during a step; one controller in two threads is safe."""

from __future__ import annotations

import threading
import time

import numpy as np

import quadmppi


def test_the_gil_is_released_during_a_step():
    # K large enough that one step lasts tens of milliseconds.
    ctrl = quadmppi.Controller("circle", backend="cpu", samples=1 << 18, seed=0)
    s = ctrl.reference_state(0.0)
    ctrl.step(s, 0.0)  # warm-up: buffers and threads
    windows = []
    done = threading.Event()

    def worker():
        for i in range(1, 4):
            started = time.perf_counter()
            ctrl.step(s, i * ctrl.dt)
            windows.append((started, time.perf_counter()))
        done.set()

    thread = threading.Thread(target=worker)
    thread.start()
    ticks = []
    while not done.is_set():
        ticks.append(time.perf_counter())  # pure Python: runs only while it holds the GIL
    thread.join()
    ticks = np.array(ticks)
    for a, b in windows:
        inside = np.count_nonzero((ticks > a + 0.2 * (b - a)) & (ticks < b - 0.2 * (b - a)))
        # Holding the GIL, a step would leave this thread no tick inside its window.
        assert inside > 100, f"only {inside} Python ticks during a {1e3 * (b - a):.1f} ms step"


def test_one_controller_two_threads_steps_one_after_the_other():
    # The threads take the step times in turn and step without a lock of their own, so one
    # may reach the controller with a time older than the other's last: that step is
    # refused (a controller's clock only moves forward) and changes nothing.
    shared = quadmppi.Controller("circle", backend="cpu", samples=2048, seed=0)
    s = shared.reference_state(0.0)
    errors, outputs, refused = [], [], []
    clock, ticks = threading.Lock(), iter(range(50))

    def worker():
        try:
            for _ in range(25):
                with clock:
                    t = next(ticks) * shared.dt
                try:
                    u = shared.step(s, t)
                except ValueError as e:
                    assert str(e).startswith("the step time must advance: "), e
                    refused.append(t)
                    continue
                assert u.shape == (4,) and np.all(np.isfinite(u))
                assert shared.stats is not None
                outputs.append(u)
        except Exception as e:  # noqa: BLE001 - reported below
            errors.append(e)

    threads = [threading.Thread(target=worker) for _ in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors, errors
    assert len(outputs) + len(refused) == 50 and len(outputs) >= 25
    assert shared.iteration == len(outputs)


def test_two_controllers_in_two_threads_fly_as_alone():
    def run(ctrl, out):
        s = ctrl.reference_state(0.0)
        for i in range(20):
            out.append(ctrl.step(s, i * ctrl.dt))

    alone = []
    run(quadmppi.Controller("precise-circle", backend="cpu", samples=512, seed=4), alone)
    results = [[], []]
    ctrls = [quadmppi.Controller("precise-circle", backend="cpu", samples=512, seed=4) for _ in range(2)]
    threads = [threading.Thread(target=run, args=(c, r)) for c, r in zip(ctrls, results)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for r in results:
        assert all(np.array_equal(a, b) for a, b in zip(r, alone)) and len(r) == 20


def test_setters_wait_for_a_step_in_another_thread():
    ctrl = quadmppi.Controller("circle", backend="cpu", samples=1 << 17, seed=0)
    s = ctrl.reference_state(0.0)
    sphere = {"kind": "sphere", "position_m": [0.0, 4.0, 4.0], "radius_m": 0.5}
    errors = []

    def stepper():
        try:
            for i in range(4):
                ctrl.step(s, i * ctrl.dt)
        except Exception as e:  # noqa: BLE001
            errors.append(e)

    t = threading.Thread(target=stepper)
    t.start()
    for _ in range(20):
        ctrl.set_obstacles([sphere])
        ctrl.set_obstacles([])
        _ = ctrl.stats, ctrl.iteration, ctrl.reference_state(0.5)
    t.join()
    assert not errors and ctrl.iteration == 4
