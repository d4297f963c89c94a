"""Types of the native module ``quadmppi._quadmppi`` (re-exported by ``quadmppi``).

State layout, shape (13,): ``[0:3]`` position (m, world, z up), ``[3:7]`` quaternion
(w, x, y, z; body to world), ``[7:10]`` velocity (m/s, world), ``[10:13]`` body rates
(rad/s, body). Control, shape (4,): thrust (N, along body +z), body-rate commands (rad/s).
"""

import os
from typing import Any, Literal, Optional, Sequence, TypedDict, Union, final

import numpy as np
import numpy.typing as npt
from typing_extensions import Unpack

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
    "identify",
    "preset_config",
    "presets",
    "vehicle",
]

__version__: str
NX: int
"""Number of state components, 13."""
NU: int
"""Number of control components, 4."""
STATE_FIELDS: tuple[str, ...]
"""Names of the 13 state components in order: p.x p.y p.z q.w q.x q.y q.z v.x v.y v.z w.x w.y w.z."""
CONTROL_FIELDS: tuple[str, ...]
"""Names of the 4 control components in order: thrust_n wx wy wz."""
MAX_SAMPLES: int
"""Most rollouts per step a controller accepts (2**26)."""
MAX_VEHICLES: int
"""Most vehicles a fleet takes (4096), as ``quadmppi fleet --vehicles``."""

# A preset's or a backend's name; any str is accepted and checked at runtime (ValueError).
_PresetName = Union[
    Literal[
        "circle",
        "figure8",
        "tilted-circle",
        "precise-circle",
        "precise-figure8",
        "precise-tilted-circle",
    ],
    str,
]
_BackendName = Union[Literal["auto", "cpu", "gpu"], str]
_ArrayLike = npt.ArrayLike
_Config = dict[str, Any]
"""A scenario file's tables as a dict: ``{"mppi": {"samples": 1024}, "cost": {...}}``."""

class _ScenarioKeywords(TypedDict, total=False):
    """The keywords ``Controller``, ``Fleet`` and ``fly`` share: besides ``preset``, where the
    scenario comes from (one of ``config`` or ``toml``) and the fields that override its own,
    as ``quadmppi fly``'s flags do. Each may be left out or None."""

    config: Optional[_Config]
    toml: Optional[Union[str, os.PathLike[str]]]
    """A scenario file's path."""
    backend: Optional[_BackendName]
    samples: Optional[int]
    """Rollouts per step K."""
    seed: Optional[int]
    horizon: Optional[int]
    """Horizon N, in steps of the control period."""
    rate: Optional[float]
    """Control steps a second (Hz), as ``--rate``."""
    vehicle: Optional[Union[dict[str, Any], str, os.PathLike[str]]]
    """A vehicle file's path or a ``vehicle()`` dict, as ``--vehicle``."""

class _BackendProperties:
    """The read-only properties ``Controller`` and ``Fleet`` both have, written once here; the
    runtime classes have no common base."""

    @property
    def dt(self) -> float:
        """The control period (s)."""
    @property
    def horizon(self) -> int:
        """Horizon N (steps of ``dt``)."""
    @property
    def backend(self) -> Literal["cpu", "gpu"]:
        """Where the rollouts run."""
    @property
    def adapter(self) -> str:
        """The adapter (or CPU) the rollouts run on."""

@final
class StepStats:
    """How one control step went (``Controller.stats``)."""

    min_cost: float
    """Smallest rollout cost (NaN when no rollout was finite)."""
    effective_sample_size: float
    """Effective sample size of the weights, 1/sum(w^2): between 1 and K (0 when none was finite)."""
    temperature: float
    """The temperature lambda the weights used (cost units; chosen each step under ``lambda = "auto"``)."""
    nonfinite_samples: int
    """Rollouts whose cost or state went non-finite (NaN or infinite) without colliding."""
    collided_samples: int
    """Rollouts that collided with an obstacle (grown by the vehicle radius)."""
    kept_previous_nominal: bool
    """True when every rollout (or the update) was non-finite and the previous nominal was kept."""
    recovered: bool
    """True when the recovery controller's command was applied (``mppi.recovery``)."""
    safe_action: bool
    """True when the control came out non-finite and hover thrust with zero rates was applied."""
    pid_thrust_n: float
    """The altitude PID's thrust correction (N), before clipping."""
    passes: int
    """Optimisation passes the step ran (``mppi.iterations``, or ``mppi.warm_start_iterations`` on a warm start)."""
    disturbance_m_s2: list[float]
    """The disturbance observer's estimate across the thrust axis (m/s^2, world); zeros without the observer."""
    thrust_efficiency: float
    """The observer's thrust efficiency (the plant's thrust per newton of the model's); 1 without it."""
    step_ms: float
    """Wall time of the Rust step (ms), without the Python call around it."""
    def to_dict(self) -> dict[str, Union[float, int, bool, list[float]]]:
        """The statistics as a dict with the attributes' names."""

@final
class Controller(_BackendProperties):
    """MPPI with the altitude PID, stepped by you.

    Built from one of ``preset`` (a name from ``presets()``), ``config`` (a dict with a
    scenario file's keys, parsed by the scenario-file parser; ``preset_config(name)`` gives
    a preset as one) or ``toml`` (a scenario file's path); none is the ``circle`` preset.
    ``backend``, ``samples``, ``seed`` and ``horizon`` override the scenario's, as
    ``quadmppi fly``'s flags do. ``rate`` (Hz) flies it at that many steps a second with
    every setting keeping its meaning, as ``--rate``: ``Controller("precise-circle",
    rate=100)`` has ``dt`` 0.01 s and 26 horizon steps over 1 s; it is applied first, so
    ``horizon`` counts steps of the new period. ``vehicle`` (a vehicle file's path or a
    dict from ``vehicle()``) replaces the model's vehicle and rescales the scenario's
    thrust and body-rate units to it, as ``--vehicle``; it is applied before ``rate``.
    The controller tracks the scenario's reference (for its
    ``duration_s``, 400 s for the presets) until ``set_reference`` replaces it.

    Thread safety: the controller is behind a lock. ``step`` releases the GIL; a second
    thread stepping the same controller waits for the first step to end.

    Raises:
        ValueError: an unknown preset or backend, a config key or value a scenario file
            would be refused for (the same message, prefixed ``config:``; a ``duration_s``
            over 1,000,000 steps among them), a K the GPU adapter cannot hold or a CPU step
            the machine's free memory cannot (``samples: ...``), or no GPU for
            ``backend="gpu"``.
        TypeError: an argument of the wrong type.

    Warns:
        RuntimeWarning: on the CPU backend, when a short calibration estimates a control
            step over the control period (``samples: ...``, with what was measured).
    """

    def __new__(
        cls,
        preset: Optional[_PresetName] = None,
        **scenario: Unpack[_ScenarioKeywords],
    ) -> Controller: ...
    def step(self, state: _ArrayLike, t: float) -> npt.NDArray[np.float64]:
        """One control step from the measured ``state`` (13,) at time ``t`` (s).

        Call it once per ``dt``. The GIL is released while the rollouts run.

        Returns:
            The control, shape (4,): thrust (N), body-rate commands (rad/s).

        Raises:
            ValueError: ``state`` not of shape (13,), a non-finite component
                (``state[3] (q.w) must be finite (got nan)``), a quaternion whose norm
                is not within 0.1 of 1 (``state[3:7] (q): quaternion norm 0 is not near 1
                (allowed 0.9–1.1)``; a near-unit one is normalised), a non-finite ``t``,
                or a K the GPU adapter cannot hold.
        """
    @property
    def stats(self) -> Optional[StepStats]:
        """How the last step went; None before the first."""
    def set_reference(
        self,
        times: _ArrayLike,
        positions: _ArrayLike,
        yaw: Optional[_ArrayLike] = None,
        velocities: Optional[_ArrayLike] = None,
    ) -> None:
        """Tracks the path through ``positions`` (N, 3) (m) at ``times`` (N,) (s), from the next step on.

        ``yaw`` (N,) (rad about world z from +x) defaults to the direction of travel;
        ``velocities`` (N, 3) (m/s) to central differences of the positions. Resampled
        every ``dt`` by cubic Hermite segments; past the last point the reference holds it.

        Raises:
            ValueError: shapes that do not match ``times``, fewer than two points, a
                non-finite value, times that do not increase, or a gap over 1 s (the
                message names the point: ``point 2, t_s: times must increase ...``).
        """
    def set_obstacles(self, obstacles: Sequence[dict[str, Any]], seen_at_s: float = 0.0) -> None:
        """Replaces the obstacles the rollouts avoid, from the next step on.

        Each dict has a scenario file's ``[[obstacles]]`` keys: ``kind`` ("sphere" or
        "cylinder"), ``position_m`` (centre, or a cylinder's base centre, m), ``radius_m``,
        and optionally ``velocity_m_s`` and ``height_m`` (a cylinder's). Positions are
        where the obstacles were at ``seen_at_s`` (s, the step clock). At most 64; an empty
        list removes them all. On an error the previous obstacles stay.

        Raises:
            ValueError: a key or value a scenario file would be refused for (the same
                message, prefixed ``obstacles:``), or a non-finite ``seen_at_s``.
        """
    def reference_state(self, t: float) -> npt.NDArray[np.float64]:
        """The reference state (13,) at time ``t`` (s): the start at 0, the target of the error."""
    @property
    def nominal(self) -> npt.NDArray[np.float64]:
        """The nominal control sequence (N, 4) the next step starts from."""
    @property
    def iteration(self) -> int:
        """Control steps taken so far."""
    @property
    def samples(self) -> int:
        """Rollouts per step K."""
    @property
    def scenario(self) -> str:
        """The scenario's name."""
    @property
    def duration(self) -> float:
        """How long the scenario's reference lasts (s)."""

@final
class Fleet(_BackendProperties):
    """B controllers over one backend, stepped in lockstep (one rollout job per step).

    Built as ``quadmppi fleet`` builds its vehicles: from one scenario (``preset``,
    ``config`` or ``toml``, as for ``Controller``), vehicle b has seed ``seed + b``, its
    path shifted onto a square grid ``spread`` metres apart (default 10) and started b/B of
    a loop further along it, and flies ``shapes[b % len(shapes)]`` when shapes are given
    ("circle", "figure8", "tilted-circle", "line"). The vehicles share the model, cost and
    sampling; each has its own state, nominal, PID, reference, obstacles and noise. On the
    CPU backend vehicle b computes bit for bit what a ``Controller`` of its scenario does.
    ``vehicle`` (a vehicle file's path or a ``vehicle()`` dict) and ``rate`` apply to every
    vehicle, as for ``Controller``.

    Thread safety as for ``Controller``: one lock, the GIL released during a step.

    Raises:
        ValueError: as ``Controller``, and ``vehicles`` outside 1..=4096, a negative
            ``spread`` or an unknown shape (the CLI's words for ``quadmppi fleet``).
    """

    def __new__(
        cls,
        preset: Optional[_PresetName] = None,
        *,
        vehicles: Optional[int] = None,
        spread: Optional[float] = None,
        shapes: Optional[Sequence[str]] = None,
        **scenario: Unpack[_ScenarioKeywords],
    ) -> Fleet: ...
    def step(self, states: _ArrayLike, t: float) -> npt.NDArray[np.float64]:
        """One step of every active vehicle from ``states`` (B, 13) at time ``t`` (s); the controls (B, 4).

        An inactive vehicle's row repeats its last control (zeros before its first step).
        Every input is checked before any rollout runs: on an error no vehicle has stepped.

        Raises:
            ValueError: states not of shape (B, 13), a non-finite component
                (``states[2, 3] (q.w) must be finite (got nan)``), a quaternion whose
                norm is not within 0.1 of 1 (``states[2, 3:7] (q): ...``; a near-unit one
                is normalised), a non-finite ``t``.
        """
    @property
    def stats(self) -> Optional[list[StepStats]]:
        """Each vehicle's statistics of the last step (``step_ms`` is the fleet's); None before the first."""
    def reference_states(self, t: float) -> npt.NDArray[np.float64]:
        """Every vehicle's reference state (B, 13) at time ``t`` (s)."""
    def set_reference(
        self,
        b: int,
        times: _ArrayLike,
        positions: _ArrayLike,
        yaw: Optional[_ArrayLike] = None,
        velocities: Optional[_ArrayLike] = None,
    ) -> None:
        """Vehicle ``b`` tracks this path from the next step on (as ``Controller.set_reference``)."""
    def set_obstacles(self, b: int, obstacles: Sequence[dict[str, Any]], seen_at_s: float = 0.0) -> None:
        """Replaces vehicle ``b``'s obstacles (as ``Controller.set_obstacles``); every vehicle keeps as many as the others."""
    def set_active(self, b: int, on: bool) -> None:
        """Takes vehicle ``b`` out of the steps (its rollouts are not run) or back in."""
    def is_active(self, b: int) -> bool:
        """True when vehicle ``b`` takes part in the steps."""
    batched: bool
    """True (the default): one job per step; False: the vehicles' batches one after another (same controls)."""
    @property
    def vehicles(self) -> int:
        """Vehicles in the fleet B."""
    def __len__(self) -> int: ...
    @property
    def scenarios(self) -> list[str]:
        """Each vehicle's scenario name (``<base>#b``)."""
    @property
    def samples(self) -> int:
        """Rollouts per vehicle and step K."""

def fly(
    preset: Optional[_PresetName] = None,
    *,
    duration: Optional[float] = None,
    observer: Optional[bool] = None,
    **scenario: Unpack[_ScenarioKeywords],
) -> dict[str, Any]:
    """Flies a scenario with the library's f64 plant; the summary of ``quadmppi fly --json``.

    The scenario comes from ``preset``, ``config`` or ``toml`` as for ``Controller``; the
    keywords override its fields (``observer``: ``observer.enabled``, as ``--observer`` and
    ``--no-observer``; ``vehicle``: a vehicle file's path or ``vehicle()``'s dict, as
    ``--vehicle``). Keys include ``rms_position_error_m``,
    ``max_position_error_m``, ``rms_position_error_after_first_loop_m`` (None under one
    loop), ``ms_per_step_median``, ``diverged``, ``backend``, ``samples`` and ``seed``.
    The GIL is released during the flight; it runs to its end (Ctrl-C waits for it).
    A ``duration`` over 1,000,000 steps is a ValueError before anything is allocated; a
    CPU step over the free memory a ValueError, one estimated over the control period a
    RuntimeWarning, as for ``Controller``.
    """

def bench(
    backend: Union[Literal["auto", "cpu", "gpu", "all"], str] = "all",
    samples: Optional[Union[int, Sequence[int]]] = None,
    horizon: int = 20,
    iters: int = 20,
    with_scalar: bool = False,
    vehicles: int = 1,
) -> list[dict[str, Any]]:
    """Times controller steps per backend and K: the rows of ``quadmppi bench --json``.

    ``backend="auto"`` times the one a flight would take: a hardware GPU, else the CPU.

    With ``vehicles`` > 1 each backend and K is timed as one fleet of B vehicles and as B
    separate batches (rows with ``batched`` True and False); K is per vehicle.

    ``samples`` defaults to [500, 4096, 65536]. Each row has ``backend``, ``path``
    (lanes, scalar or wgsl), ``adapter``, ``samples``, ``horizon``, ``iters``,
    ``ms_per_iter_median``, ``ms_per_iter_p90``, ``ms_per_iter_p99``,
    ``ms_per_iter_max``, ``warmup_steps``, ``sample_steps_per_s`` (every pass's rollout
    steps), ``passes_per_step``, ``trajectory`` (always ``circle`` here),
    ``kernel_ms_median`` and ``peak_rss_mib``. Each row's timed steps follow an untimed
    warm-up of at least 3 steps and 0.5 s (at most 500 steps).
    """

def adapters() -> dict[str, Any]:
    """Every wgpu adapter found and what ``backend="auto"`` and ``"gpu"`` pick, and why."""

def presets() -> list[str]:
    """The built-in presets' names, the paper's three first."""

def preset_config(name: _PresetName) -> dict[str, Any]:
    """A preset as a config dict (every key of its scenario file), to edit and pass as ``config=``."""
def vehicle(path: Union[dict[str, Any], str, os.PathLike[str]]) -> dict[str, Any]:
    """A vehicle as a dict with a vehicle file's ``[vehicle]`` keys (``vehicles/*.toml``).

    Reads the vehicle file at ``path``, or checks a dict with those keys; the result is
    ready to edit and pass as ``vehicle=`` to ``Controller`` or ``fly``, which put its
    mass, thrust range, rate loop, drag and delay in the model and rescale the scenario's
    thrust and body-rate noise and costs to it, as ``quadmppi fly --vehicle`` does.

    Raises:
        ValueError: a file that cannot be read, or a key or value a vehicle file would be
            refused for (the same message, prefixed ``vehicle:``).
        TypeError: neither a dict nor a path.
    """
def identify(
    log: Union[str, os.PathLike[str]],
    *,
    vehicle: Optional[Union[dict[str, Any], str, os.PathLike[str]]] = None,
    name: Optional[str] = None,
) -> dict[str, Any]:
    """A vehicle fitted to the flight log at ``log``, as ``quadmppi identify --json``.

    The log is a CSV naming ``t_s``, the state (``px`` ... ``wz``) and the command
    (``thrust_n``, ``rate_cmd_x`` ... ``rate_cmd_z``), one row per control step.
    ``vehicle`` is the base whose name, thrust range and limits are kept (default the
    paper's); ``name`` names the result (default the log's file name). The result's
    ``"vehicle"`` is a dict to pass as ``vehicle=``; beside it ``delay_steps``, the fits'
    residuals, ``steady_acceleration_m_s2``, the 1 s prediction errors with the
    identified and the base vehicle, what was ``assumed``, each fitted parameter's
    ``sensitivity`` and the ``uncertain`` ones, each also issued as a ``RuntimeWarning``.
    ``fly``'s own ``flight.csv`` is read as a log too.

    Raises:
        ValueError: a log that cannot be read, lacks a column, holds a non-finite value or
            non-uniform steps, or does not excite a parameter (the message names it).
    """
