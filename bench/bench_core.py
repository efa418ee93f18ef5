"""Core speed, side by side in one run: plain-float kernels against a numpy formulation.

Prints medians over repeated runs (these machines are noisy; compare ratios, not absolutes).
Targets on a 2-core machine: 25-frame prediction well under 1 ms, 250-frame under 5 ms.
"""

from __future__ import annotations

import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from core import Linkage, predict, protocol_paths, weighted_pseudoinverse_step, wrist_jacobian
from core.predict import geometry, open_loop_angles
from core.sensitivity import _geom, _open_loop_columns, open_loop_batch
from core.synthetic import synthetic_reach

W = np.array([3.0, 1.0, 1.5, 1.0])


def median_time(fn, repeats: int, inner: int = 1) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(inner):
            fn()
        times.append((time.perf_counter() - t0) / inner)
    return statistics.median(times)


def numpy_open_loop(linkage, theta0, path, w7):
    th = np.array(theta0, dtype=float)
    out = [th]
    for k in range(1, len(path)):
        th = th + weighted_pseudoinverse_step(
            wrist_jacobian(linkage, th), w7, path[k] - path[k - 1]
        )
        out.append(th)
    return np.array(out)


def bench_frames(L: Linkage, frames: int) -> tuple[int, float, float, float, float]:
    pp = protocol_paths(L, duration=(frames - 1) / 25.0, rate=25.0)[0]
    prob = synthetic_reach(L, pp.path, W)
    th0 = prob.theta[0]
    w7 = W[[0, 0, 1, 2, 2, 3, 3]]
    reps = 30 if frames == 25 else 15
    scalar = median_time(lambda: predict(L, th0, pp.path, W), reps, 20)
    closed = median_time(lambda: predict(L, th0, pp.path, W, closed_loop=True), reps, 20)
    numpy_ = median_time(lambda: numpy_open_loop(L, th0, pp.path, w7), reps, 3)
    c1 = median_time(lambda: prob.criterion("C1", W), reps, 20)
    return frames, scalar, closed, numpy_, c1


def _batch_times(L: Linkage, th0, inc, q, reps: int) -> tuple[float, float, float]:
    """Median seconds of N scalar runs, the per-angle-array kernel and the stacked one."""
    geom, geom_scalar = _geom(L), geometry(L)
    inc_list = [tuple(r) for r in inc.tolist()]
    rows = [tuple(r) for r in q.tolist()]
    scalar = median_time(
        lambda: [open_loop_angles(th0.tolist(), inc_list, r, geom_scalar) for r in rows], reps
    )
    arrays = median_time(lambda: _open_loop_columns(geom, th0, inc, q, 0.0), reps)
    stacked = median_time(lambda: open_loop_batch(L, th0, inc, q), reps)
    return scalar, arrays, stacked


def batch_table(L: Linkage) -> None:
    """The open-loop recursion for N weight sets at once (the fit's screen, cheap starts and
    population search): N scalar runs, the scalar kernels on per-angle arrays (the batch before
    this table), and the stacked kernel ``open_loop_batch`` uses now."""
    print("\nN weight sets at once, ms per call (medians; compare ratios)")
    head = (f"{'frames':>6} {'N':>4}  {'N scalar runs':>13}  {'per-angle arrays':>16}  "
            f"{'stacked':>8}  {'arrays/stacked':>14}  {'scalar/stacked':>14}")  # fmt: skip
    print(head)
    print("-" * len(head))
    gen = np.random.default_rng(0)
    for frames in (25, 150):
        pp = protocol_paths(L, duration=(frames - 1) / 25.0, rate=25.0)[3]
        th0 = synthetic_reach(L, pp.path, W).theta[0]
        inc = np.diff(pp.path, axis=0)
        for n in (6, 24, 64, 128):
            q = np.exp(-2.0 * gen.uniform(0.0, 3.0, (n, 7)))
            reps = 15 if frames == 25 else 7
            scalar, arrays, stacked = _batch_times(L, th0, inc, q, reps)
            print(f"{frames:>6} {n:>4}  {scalar * 1e3:>13.2f}  {arrays * 1e3:>16.2f}  "
                  f"{stacked * 1e3:>8.2f}  {arrays / stacked:>13.2f}x  "
                  f"{scalar / stacked:>13.2f}x")  # fmt: skip


def main() -> None:
    L = Linkage.from_stature(1.75)
    rows = [bench_frames(L, frames) for frames in (25, 250)]
    print("median wall time per call, ms (2-core machine; compare ratios)")
    print(f"{'frames':>6}  {'predict open':>12}  {'predict closed':>14}  {'numpy open loop':>15}  "
          f"{'numpy/scalar':>12}  {'C1 eval':>8}")  # fmt: skip
    for frames, scalar, closed, numpy_, c1 in rows:
        print(f"{frames:>6}  {scalar * 1e3:>12.3f}  {closed * 1e3:>14.3f}  {numpy_ * 1e3:>15.3f}  "
              f"{numpy_ / scalar:>11.1f}x  {c1 * 1e3:>8.3f}")  # fmt: skip
    batch_table(L)


if __name__ == "__main__":
    main()
