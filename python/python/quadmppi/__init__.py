"""MPPI control of quadrotors: the quadmppi Rust library, from Python.

The controller runs in a loop you own. Build it from a preset, a config dict or a scenario
file; each period ``dt`` hand it the measured state and the time, and apply the control it
returns::

    import numpy as np
    import quadmppi

    ctrl = quadmppi.Controller("precise-circle", backend="cpu", seed=0)
    state = ctrl.reference_state(0.0)          # start on the path
    for i in range(100):
        u = ctrl.step(state, i * ctrl.dt)      # thrust (N), body-rate commands (rad/s)
        state = my_vehicle(state, u)           # your plant, estimator, radio link ...

Frames and units (the Rust crate's, everywhere):

- World frame: x, y horizontal, z up; gravity (0, 0, -9.81) m/s^2.
- State, a float array of shape (13,), in this order (``STATE_FIELDS``):
  ``[0:3]`` position p (m, world); ``[3:7]`` attitude quaternion q, scalar first
  (w, x, y, z), body to world (it need not be normalised); ``[7:10]`` velocity v
  (m/s, world); ``[10:13]`` body rates omega (rad/s, body frame).
- Control, shape (4,) (``CONTROL_FIELDS``): total thrust F (N, along body +z) and the
  desired body rates (rad/s, body frame), already clipped to the model's limits.
- Time step ``Controller.dt``: 0.05 s (20 Hz) for the presets.

The harness flies and times it as the ``quadmppi`` command line does: ``fly`` returns the
summary of ``quadmppi fly --json``, ``bench`` the rows of ``quadmppi bench --json`` and
``adapters`` the report of ``quadmppi adapters --json``.

Long calls (a step, a flight, a benchmark) release the GIL. Bad input raises ``ValueError``
(or ``TypeError`` for a wrong type) worded as the command line words the same mistake.

Many vehicles at once go in a ``Fleet``: B controllers over one backend, stepped in
lockstep with ``Fleet.step(states (B, 13), t) -> (B, 4)``, their rollouts one job per step.
"""

from ._quadmppi import (
    CONTROL_FIELDS,
    MAX_SAMPLES,
    MAX_VEHICLES,
    NU,
    NX,
    STATE_FIELDS,
    Controller,
    Fleet,
    StepStats,
    __version__,
    adapters,
    bench,
    fly,
    preset_config,
    presets,
)

__all__ = [
    "CONTROL_FIELDS",
    "MAX_SAMPLES",
    "MAX_VEHICLES",
    "NU",
    "NX",
    "STATE_FIELDS",
    "Controller",
    "Fleet",
    "StepStats",
    "__version__",
    "adapters",
    "bench",
    "fly",
    "preset_config",
    "presets",
]
