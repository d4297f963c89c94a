"""The controller flying a plant written in plain numpy, in a loop owned by Python.

The plant is the documented model (the Rust harness's ``plant_derivative`` and
``Plant::step``), integrated with RK4 in float64 every ``dt``:

    p' = v
    q' = 1/2 q (x) (0, omega)                      quaternion (w, x, y, z), body to world
    v' = R(q) e_z F / m - g e_z - (c_v / m) v       thrust F along body +z, linear drag
    omega' = (omega_d - omega) / tau - c_omega omega   first-order body-rate lag, damping

with the commanded thrust clipped to [thrust_min, thrust_max] (and its rate limited when
``max_thrust_rate_n_s`` > 0), each rate command to +-rate_command_limit, and after the step
the quaternion normalised, the speed clipped to max_speed and the body-rate norm to
max_rate. The model's numbers come from the preset (``quadmppi.preset_config``).

Run it (the full precise circle, K = 4096, takes about 20 s on two cores):

    python python/examples/closed_loop.py --duration 400 --seed 0
    python python/examples/closed_loop.py --duration 20 --compare   # beside quadmppi.fly

It prints the RMS position error (whole flight and after the first loop, as
``quadmppi fly`` reports them) and the mean time of ``Controller.step``.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

import quadmppi


class Plant:
    """The quadrotor model in float64, RK4, as the Rust harness integrates it."""

    def __init__(self, model: dict, state: np.ndarray):
        self.m = float(model["mass_kg"])
        self.drag = float(model["linear_drag"])
        self.tau = float(model["rate_time_constant_s"])
        self.damping = float(model["rate_damping"])
        self.thrust_min = float(model["thrust_min_n"])
        self.thrust_max = float(model["thrust_max_n"])
        self.rate_limit = float(model["rate_command_limit_rad_s"])
        self.max_speed = float(model["max_speed_m_s"])
        self.max_rate = float(model["max_rate_rad_s"])
        self.max_thrust_rate = float(model["max_thrust_rate_n_s"])
        self.dt = float(model["dt_s"])
        self.g = float(model["gravity_m_s2"])
        self.state = np.array(state, dtype=np.float64)
        self.applied_thrust = self.m * self.g

    def derivative(self, s: np.ndarray, u: np.ndarray) -> np.ndarray:
        """ds/dt of state ``s`` (13,) under the clipped control ``u`` (4,), in still air."""
        qw, qx, qy, qz = s[3:7]
        wx, wy, wz = s[10:13]
        d = np.empty(13)
        d[0:3] = s[7:10]
        # q (x) (0, omega) / 2, the Hamilton product with a pure quaternion.
        d[3] = 0.5 * (-qx * wx - qy * wy - qz * wz)
        d[4] = 0.5 * (qw * wx + qy * wz - qz * wy)
        d[5] = 0.5 * (qw * wy + qz * wx - qx * wz)
        d[6] = 0.5 * (qw * wz + qx * wy - qy * wx)
        z_body = np.array(
            [
                2.0 * (qx * qz + qw * qy),
                2.0 * (qy * qz - qw * qx),
                1.0 - 2.0 * (qx * qx + qy * qy),
            ]
        )
        d[7:10] = z_body * (u[0] / self.m) - np.array([0.0, 0.0, self.g]) - s[7:10] * (self.drag / self.m)
        d[10:13] = (u[1:4] - s[10:13]) / self.tau - s[10:13] * self.damping
        return d

    def step(self, command: np.ndarray) -> np.ndarray:
        """Clips ``command``, integrates one RK4 step of ``dt``; returns the control applied."""
        thrust = float(command[0])
        if self.max_thrust_rate > 0.0:
            d = self.max_thrust_rate * self.dt
            thrust = min(max(thrust, self.applied_thrust - d), self.applied_thrust + d)
        u = np.empty(4)
        u[0] = min(max(thrust, self.thrust_min), self.thrust_max)
        u[1:4] = np.clip(command[1:4], -self.rate_limit, self.rate_limit)
        h, s = self.dt, self.state
        k1 = self.derivative(s, u)
        k2 = self.derivative(s + k1 * (0.5 * h), u)
        k3 = self.derivative(s + k2 * (0.5 * h), u)
        k4 = self.derivative(s + k3 * h, u)
        nxt = s + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0)
        nxt[3:7] /= np.linalg.norm(nxt[3:7])
        speed = np.linalg.norm(nxt[7:10])
        if speed > self.max_speed:
            nxt[7:10] *= self.max_speed / speed
        rate = np.linalg.norm(nxt[10:13])
        if rate > self.max_rate:
            nxt[10:13] *= self.max_rate / rate
        if np.all(np.isfinite(nxt)):
            self.state = nxt
        self.applied_thrust = u[0]
        return u


def fly(
    preset: str = "precise-circle",
    duration: float = 400.0,
    seed: int = 0,
    samples: int | None = None,
    backend: str = "cpu",
) -> dict:
    """Flies ``preset`` for ``duration`` s with the numpy plant; the errors and step times."""
    config = quadmppi.preset_config(preset)
    controller = quadmppi.Controller(preset, backend=backend, seed=seed, samples=samples)
    dt = controller.dt
    period = float(config["reference"]["period_s"])
    threshold = float(config["divergence_threshold_m"])
    plant = Plant(config["model"], controller.reference_state(0.0))
    steps = round(duration / dt)
    sum_sq = sum_sq_late = 0.0
    n = n_late = 0
    max_err = 0.0
    step_s = []
    for i in range(steps):
        t = i * dt
        started = time.perf_counter()
        u = controller.step(plant.state, t)
        step_s.append(time.perf_counter() - started)
        plant.step(u)
        t_after = (i + 1) * dt
        err = float(np.linalg.norm(plant.state[0:3] - controller.reference_state(t_after)[0:3]))
        sum_sq += err * err
        n += 1
        max_err = max(max_err, err)
        if t_after > period + 1e-9:
            sum_sq_late += err * err
            n_late += 1
        if not math.isfinite(err) or err > threshold:
            break
    return {
        "steps": n,
        "rms_position_error_m": math.sqrt(sum_sq / n),
        "rms_position_error_after_first_loop_m": math.sqrt(sum_sq_late / n_late) if n_late else None,
        "max_position_error_m": max_err,
        "mean_step_ms": 1e3 * sum(step_s) / len(step_s),
        "median_step_ms": 1e3 * float(np.median(step_s)),
        "samples": controller.samples,
        "backend": controller.backend,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--preset", default="precise-circle", choices=quadmppi.presets())
    parser.add_argument("--duration", type=float, default=400.0, help="flight length (s), default 400")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--samples", type=int, default=None, help="K (default: the preset's, 4096 for precise-circle)")
    parser.add_argument("--backend", default="cpu", choices=["auto", "cpu", "gpu"])
    parser.add_argument("--compare", action="store_true", help="also fly quadmppi.fly (the Rust plant) with the same seed")
    args = parser.parse_args()

    r = fly(args.preset, args.duration, args.seed, args.samples, args.backend)
    late = r["rms_position_error_after_first_loop_m"]
    print(
        f"{args.preset}, K = {r['samples']}, seed {args.seed}, {r['steps']} steps on {r['backend']} (numpy plant): "
        f"RMS {r['rms_position_error_m']:.5f} m, after loop 1 "
        + (f"{late:.5f} m" if late is not None else "n/a (under one loop)")
        + f", max {r['max_position_error_m']:.4f} m; "
        f"Controller.step mean {r['mean_step_ms']:.3f} ms, median {r['median_step_ms']:.3f} ms"
    )
    if args.compare:
        rust = quadmppi.fly(args.preset, duration=args.duration, seed=args.seed, samples=args.samples, backend=args.backend)
        rust_late = rust["rms_position_error_after_first_loop_m"]
        print(
            f"quadmppi.fly (Rust plant), same seed: RMS {rust['rms_position_error_m']:.5f} m, after loop 1 "
            + (f"{rust_late:.5f} m" if rust_late is not None else "n/a (under one loop)")
            + f", max {rust['max_position_error_m']:.4f} m; step median {rust['ms_per_step_median']:.3f} ms"
        )
        ratio = r["rms_position_error_m"] / rust["rms_position_error_m"]
        print(f"numpy plant / Rust plant RMS: {ratio:.4f} ({100 * (ratio - 1):+.2f} %)")


if __name__ == "__main__":
    main()
