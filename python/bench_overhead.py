"""What a Python call adds to a controller step: Controller.step timed with timeit, beside
the Rust step timed by `quadmppi bench` (in-process and, when built, the binary), at K = 500.

    python python/bench_overhead.py [--samples 500] [--iters 2000] [--rounds 5]

Each step starts from the reference state at its time, as `quadmppi bench` steps do. Three
measures of the overhead:

1. timeit's median Controller.step minus `quadmppi.bench`'s median step (the same
   process, alternated round by round; the median over rounds of the paired differences,
   so the machine's drift hits both sides);
2. per call, the call's wall time minus the Rust step's own time measured inside the
   binding (``Controller.stats.step_ms``): conversion of the state, the GIL release, the
   lock and the output array, with the step's own noise taken out;
3. a controller with K = 1, N = 1, whose step is nearly free, timed as in 2.

Measure 1 times the steps back to back as the Rust loop does; a Python loop that does more
between steps (a plant, an estimator) finds the CPU backend's worker threads asleep and
pays their wake-up inside the Rust step, which measure 2 leaves out.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import platform
import shutil
import statistics
import subprocess
import time
import timeit

import quadmppi


def python_steps(ctrl: quadmppi.Controller, iters: int) -> list[float]:
    """Per-call wall times (s) of `iters` Controller.step calls back to back, as
    `quadmppi bench` runs its steps: one timeit.Timer, `repeat(iters, number=1)`."""
    dt = ctrl.dt
    calls = iter([(ctrl.reference_state(i * dt), i * dt) for i in range(iters + 2)])
    step = ctrl.step
    timer = timeit.Timer(lambda: step(*next(calls)))
    timer.repeat(repeat=2, number=1)  # warm-up, as `quadmppi bench` does
    return timer.repeat(repeat=iters, number=1)


def python_overhead(ctrl: quadmppi.Controller, iters: int) -> tuple[list[float], list[float]]:
    """Per call: the wall time (s) of Controller.step and the Rust step's own time inside
    it (`stats.step_ms`), read between the calls."""
    dt = ctrl.dt
    states = [ctrl.reference_state(i * dt) for i in range(iters)]
    calls: list[float] = []
    inner: list[float] = []
    clock = time.perf_counter
    for i in range(iters):
        s, t = states[i], i * dt
        started = clock()
        ctrl.step(s, t)
        calls.append(clock() - started)
        stats = ctrl.stats
        assert stats is not None
        inner.append(stats.step_ms * 1e-3)
    return calls, inner


def find_cli() -> str | None:
    if os.environ.get("QUADMPPI_BIN"):
        return os.environ["QUADMPPI_BIN"]
    repo = pathlib.Path(__file__).resolve().parents[1]
    target = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", repo / "target"))
    candidate = target / "release" / "quadmppi"
    return str(candidate) if candidate.is_file() else shutil.which("quadmppi")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--samples", type=int, default=500)
    parser.add_argument("--iters", type=int, default=2000, help="timed steps per round and measure")
    parser.add_argument("--rounds", type=int, default=5)
    args = parser.parse_args()
    k = args.samples

    ctrl = quadmppi.Controller("circle", backend="cpu", samples=k, seed=0)
    tiny = quadmppi.Controller("circle", backend="cpu", samples=1, horizon=1, seed=0)
    rust_medians: list[float] = []
    py_medians: list[float] = []
    per_call: list[float] = []
    tiny_calls: list[float] = []
    tiny_inner: list[float] = []
    for _ in range(args.rounds):
        row = quadmppi.bench(backend="cpu", samples=[k], iters=args.iters)[0]
        rust_medians.append(row["ms_per_iter_median"] * 1e-3)
        py_medians.append(statistics.median(python_steps(ctrl, args.iters)))
        calls, inner = python_overhead(ctrl, args.iters)
        per_call.extend(c - r for c, r in zip(calls, inner))
        calls, inner = python_overhead(tiny, args.iters)
        tiny_calls.extend(calls)
        tiny_inner.extend(inner)

    cli = find_cli()
    cli_median = None
    if cli:
        out = subprocess.run(
            [cli, "bench", "--backend", "cpu", "--samples", str(k), "--iters", str(args.iters), "--json", "-q"],
            capture_output=True,
            text=True,
            check=True,
        )
        cli_median = json.loads(out.stdout)[0]["ms_per_iter_median"] * 1e-3

    us = 1e6
    rust, py = statistics.median(rust_medians), statistics.median(py_medians)
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, Python {platform.python_version()}, quadmppi {quadmppi.__version__}")
    print(f"K = {k}, N = 20, CPU backend ({row['adapter']}), {args.rounds} rounds of {args.iters} steps")
    print(f"Rust step, quadmppi.bench (lanes):  median {rust * us:8.1f} us  (per round: {', '.join(f'{m * us:.1f}' for m in rust_medians)})")
    if cli_median is not None:
        print(f"Rust step, `quadmppi bench` binary: median {cli_median * us:8.1f} us")
    else:
        print("Rust step, `quadmppi bench` binary: not found (cargo build --release, or QUADMPPI_BIN)")
    print(f"Controller.step via timeit:         median {py * us:8.1f} us  (per round: {', '.join(f'{m * us:.1f}' for m in py_medians)})")
    paired = statistics.median(p - r for p, r in zip(py_medians, rust_medians))
    print(f"overhead 1, timeit median - bench median, paired by round: median {paired * us:+6.1f} us")
    print(f"overhead 2, per call, call - Rust step inside it: median {statistics.median(per_call) * us:6.2f} us, p90 {statistics.quantiles(per_call, n=10)[-1] * us:6.2f} us")
    print(
        f"overhead 3, a K = 1, N = 1 step, per call:         median {statistics.median(tiny_calls) * us:6.2f} us "
        f"(of which the Rust step {statistics.median(tiny_inner) * us:.2f} us)"
    )


if __name__ == "__main__":
    main()
