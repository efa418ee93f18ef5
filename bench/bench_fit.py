"""Fitting speed and quality, side by side in one run on the same trials.

The 12 protocol paths (25 frames at 25 Hz) of a 1.75 m mannequin, made with weights 3, 1, 1.5,
1 and 0.5 deg white noise on the measured angles. For each method: median wall time per trial,
median criterion evaluations, median criterion reached, and the criterion relative to the true
weights' value. The paper reports 200-300 s for a C3 fit of a 25-frame trial and 8-10 times
more for C1 (Mathematica, 1996). Then a batch of ``--batch`` trials on 2 processes.

    python bench/bench_fit.py [--batch 1000]
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from pathlib import Path

import numpy as np
from scipy.optimize import dual_annealing

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from core import Linkage, protocol_paths
from core.batch import fit_many
from core.fit import RATIO_RANGE, Scenario, _Objective, anneal, fit_fast
from core.synthetic import synthetic_reach

W = np.array([3.0, 1.0, 1.5, 1.0])
PAPER_SECONDS = {"C3": (200.0, 300.0), "C1": (1600.0, 3000.0)}


def trials(n: int, noise: float = 0.5):
    L = Linkage.from_stature(1.75)
    paths = protocol_paths(L)
    return [synthetic_reach(L, paths[i % 12].path, W, noise_deg=noise, rng=100 + i, name=paths[i % 12].code)
            for i in range(n)]  # fmt: skip


def run_dual_annealing(prob, criterion: str, seed: int):
    obj = _Objective(prob, Scenario.four(), criterion)
    t0 = time.perf_counter()
    res = dual_annealing(lambda x: obj.value(np.exp(x)), [(0.0, math.log(RATIO_RANGE))] * 4,
                         seed=seed, maxfun=2000)  # fmt: skip
    return time.perf_counter() - t0, obj.evaluations, float(res.fun)


def resampled(path: np.ndarray, frames: int) -> np.ndarray:
    """The path at ``frames`` evenly spaced samples (linear interpolation)."""
    t = np.linspace(0.0, len(path) - 1.0, frames)
    return np.stack([np.interp(t, np.arange(len(path)), path[:, k]) for k in range(3)], axis=1)


METHODS = (("fast (default)", {}),
           ("fast, search='local'", {"search": "local"}),
           ("fast, 1 start, local", {"search": "local", "starts": 1, "screen": 16}),
           ("before: finite diff.", {"derivatives": "finite"}))  # fmt: skip


def time_table(n: int = 12) -> None:
    """The default fit against the paper's 2000 annealing iterations on the same trial, at 25
    and 150 frames: per trial the ratio of their times, then medians (issue 12's target: at
    most 0.04x at 25 frames and 0.1x at 150). Trial by trial, the annealing and each method run
    one after another, so that a slow spell of a shared machine weighs on both sides of a
    ratio."""
    L = Linkage.from_stature(1.75)
    paths = protocol_paths(L)
    print("default fit (C1) vs anneal C1 2000 it., same trial; medians over", n, "trials")
    head = (f"{'frames':>6} {'method':<26} {'time ms':>9} {'evals':>7} {'anneal ms':>10} "
            f"{'ratio':>7} {'C1 vs anneal':>13}")  # fmt: skip
    print(head)
    print("-" * len(head))
    for frames in (25, 150):
        probs = [synthetic_reach(L, resampled(paths[i % 12].path, frames), W, noise_deg=0.5,
                                 rng=300 + i) for i in range(n)]  # fmt: skip
        ann_t = []
        rows: dict[str, list[tuple[float, int, float]]] = {name: [] for name, _ in METHODS}
        for p in probs:
            t0 = time.perf_counter()
            a = anneal(p, "C1", early_stop=False, rng=0)
            ann_t.append(time.perf_counter() - t0)
            for name, opts in METHODS:
                t0 = time.perf_counter()
                r = fit_fast(p, "C1", **opts)
                rows[name].append((time.perf_counter() - t0, r.evaluations, r.value / a.value))
        for name, _ in METHODS:
            times, evals, rel = zip(*rows[name])
            ratio = statistics.median([t / a for t, a in zip(times, ann_t)])
            print(f"{frames:>6} {name:<26} {statistics.median(times) * 1e3:>9.1f} "
                  f"{statistics.median(evals):>7.0f} {statistics.median(ann_t) * 1e3:>10.1f} "
                  f"{ratio:>6.3f}x {statistics.median(rel):>13.3f}")  # fmt: skip
    print()


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--batch", type=int, default=1000)
    ap.add_argument("--times-only", action="store_true", help="only the time table")
    args = ap.parse_args()
    time_table()
    if args.times_only:
        return
    probs = trials(12)
    methods = {
        "anneal C3 (paper, 2000 it.)": ("C3", lambda p: anneal(p, "C3", early_stop=False, rng=0)),
        "anneal C1 (paper, 2000 it.)": ("C1", lambda p: anneal(p, "C1", early_stop=False, rng=0)),
        "fast C3": ("C3", lambda p: fit_fast(p, "C3")),
        "fast C1": ("C1", lambda p: fit_fast(p, "C1")),
        "fast C1, no polish": ("C1", lambda p: fit_fast(p, "C1", polish=False)),
        "fast C1, 1 start": ("C1", lambda p: fit_fast(p, "C1", starts=1)),
    }
    rows = []
    for name, (crit, fn) in methods.items():
        times, evals, vals, rel = [], [], [], []
        for p in probs:
            t0 = time.perf_counter()
            r = fn(p)
            times.append(time.perf_counter() - t0)
            evals.append(r.evaluations)
            vals.append(r.value)
            rel.append(r.value / p.criterion(crit, W))
        rows.append((name, crit, times, evals, vals, rel))
    for crit in ("C3", "C1"):
        times, evals, vals, rel = [], [], [], []
        for i, p in enumerate(probs):
            dt, ev, v = run_dual_annealing(p, crit, i)
            times.append(dt)
            evals.append(ev)
            vals.append(v)
            rel.append(v / p.criterion(crit, W))
        rows.append((f"scipy dual_annealing {crit}", crit, times, evals, vals, rel))

    print("12 protocol trials, 25 frames, 0.5 deg noise; medians over trials (2-core machine)")
    head = (f"{'method':<30} {'time ms':>9} {'evals':>7} {'criterion':>10} {'vs truth':>9} "
            f"{'worst vs truth':>14} {'paper s / ours':>16}")  # fmt: skip
    print(head)
    print("-" * len(head))
    for name, crit, times, evals, vals, rel in rows:
        t = statistics.median(times)
        lo, hi = PAPER_SECONDS[crit]
        print(f"{name:<30} {t * 1e3:>9.1f} {statistics.median(evals):>7.0f} {statistics.median(vals):>10.4f} "
              f"{statistics.median(rel):>9.3f} {max(rel):>14.3f} {lo / t:>7.0f}-{hi / t:<8.0f}")  # fmt: skip
    fast = next(r for r in rows if r[0] == "fast C1")
    ann = next(r for r in rows if r[0] == "anneal C1 (paper, 2000 it.)")
    worse = sum(f > a + 1e-9 for f, a in zip(fast[4], ann[4]))
    print(
        f"\nfast C1 worse than annealing C1 on {worse} of {len(probs)} trials; "
        f"time ratio annealing/fast {statistics.median(ann[2]) / statistics.median(fast[2]):.1f}x"
    )

    if args.batch:
        many = trials(args.batch)
        t0 = time.perf_counter()
        items = fit_many(many, "C1", jobs=2)
        dt = time.perf_counter() - t0
        ok = sum(i.result is not None for i in items)
        print(f"\nbatch: {ok}/{len(many)} trials fitted (fast, C1) on 2 processes in {dt:.1f} s "
              f"({dt / len(many) * 1e3:.1f} ms per trial)")  # fmt: skip


if __name__ == "__main__":
    main()
