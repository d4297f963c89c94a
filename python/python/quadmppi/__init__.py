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

from typing import Literal as _Literal

import numpy as _np

from . import _quadmppi
from ._quadmppi import *  # noqa: F403 (the names of _quadmppi.__all__)

_QUATERNION_ORDERS = {"wxyz": (0, 1, 2, 3), "xyzw": (3, 0, 1, 2)}


def state(position, quaternion, velocity=(0.0, 0.0, 0.0), rates=(0.0, 0.0, 0.0), *, quat: _Literal["wxyz", "xyzw"]):
    """A state (13,) from its parts, the quaternion's order named: ``quat="wxyz"`` (scalar
    first, quadmppi's own) or ``quat="xyzw"`` (scalar last: RotorPy, SciPy's ``Rotation``,
    ROS messages). There is no default: a quaternion read in the wrong order is a valid
    rotation, so a swap would fly silently wrong.

    ``position`` (3,) m and ``velocity`` (3,) m/s in the world frame, ``rates`` (3,) rad/s
    in the body frame; the quaternion is body to world and is returned normalised.

    Raises:
        ValueError: an order other than the two, a part of the wrong shape, a non-finite
            value, or a quaternion whose norm is not within 0.1 of 1.
    """
    if not isinstance(quat, str) or quat not in _QUATERNION_ORDERS:
        raise ValueError(
            f"quat must be 'wxyz' (scalar first, quadmppi's) or 'xyzw' (scalar last: RotorPy, "
            f"SciPy, ROS) (got {quat!r})"
        )
    parts = {}
    for name, value, n in (("position", position, 3), ("quaternion", quaternion, 4), ("velocity", velocity, 3), ("rates", rates, 3)):
        a = _np.asarray(value, dtype=_np.float64)
        if a.shape != (n,):
            raise ValueError(f"{name} must have shape ({n},) (got {a.shape})")
        if not _np.all(_np.isfinite(a)):
            raise ValueError(f"{name} must be finite (got {a.tolist()})")
        parts[name] = a
    q = parts["quaternion"][list(_QUATERNION_ORDERS[quat])]
    norm = float(_np.linalg.norm(q))
    if abs(norm - 1.0) > 0.1:
        raise ValueError(f"quaternion norm {norm:g} is not near 1 (allowed 0.9-1.1)")
    return _np.concatenate([parts["position"], q / norm, parts["velocity"], parts["rates"]])


# The native module's names (its __all__, which PyO3 fills as lib.rs adds them and
# _quadmppi.pyi spells out for type checkers) and `state`.
__all__ = ["state"]
__all__ += _quadmppi.__all__
