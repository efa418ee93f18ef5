"""Figures like the paper's, if matplotlib is installed (it is optional).

* :func:`plot_profiles`: predicted (solid) against measured (dotted) angle profiles of one
  trial, seven panels (Figures 5, 7, 9);
* :func:`plot_shares`: each trial's segment shares as stacked bars, grouped by movement type,
  with the group means (Figure 10).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .batch import BatchItem
from .criteria import ReachProblem
from .errors import ErgoReachError
from .fit import FitResult
from .kinematics import ANGLE_NAMES, SEGMENT_NAMES


def _pyplot():
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise ErgoReachError("plots need matplotlib: pip install matplotlib") from None
    return plt


def plot_profiles(
    problem: ReachProblem, result: FitResult, path: str | Path, rate: float = 25.0
) -> Path:
    """Write a PNG of predicted vs measured angles (degrees) over time for the fitted weights."""
    plt = _pyplot()
    w = result.weights
    pred = np.degrees(problem.predict_open_loop(w))
    meas = np.degrees(problem.theta)
    t = np.arange(problem.frames) / rate
    fig, axes = plt.subplots(2, 4, figsize=(12, 5.5), sharex=True)
    for i, ax in enumerate(axes.flat[:7]):
        ax.plot(t, pred[:, i], "-", color="C0", label="predicted")
        ax.plot(t, meas[:, i], ":", color="k", label="measured")
        ax.set_title(f"θ{i + 1} {ANGLE_NAMES[i]}", fontsize=8)
        ax.tick_params(labelsize=7)
    axes.flat[0].legend(fontsize=7)
    ax = axes.flat[7]
    ax.axis("off")
    c = result.criteria
    ax.text(
        0.0,
        0.5,
        f"{problem.name or 'trial'}\n{result.method} fit on {result.criterion}\n"
        f"C1 {c['C1']:.2f} deg\nC2 {c['C2']:.2f} deg/frame\nC3 {c['C3']:.2f} deg\n"
        + "\n".join(f"{n} {v:.1f}%" for n, v in zip(SEGMENT_NAMES, result.segment_percent)),
        fontsize=8,
        va="center",
    )
    for ax in axes[-1]:
        ax.set_xlabel("time (s)", fontsize=8)
    fig.suptitle("Predicted (solid) and measured (dotted) angles, degrees", fontsize=10)
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out


def plot_shares(items: Sequence[BatchItem], path: str | Path) -> Path:
    """Write a PNG of segment shares (%) per trial, grouped by movement type, with means."""
    plt = _pyplot()
    ok = [it for it in items if it.result is not None]
    if not ok:
        raise ErgoReachError("no fitted trial to plot")
    types = sorted({it.movement for it in ok})
    fig, axes = plt.subplots(len(types), 1, figsize=(9, 2.4 * len(types)), squeeze=False)
    for ax, typ in zip(axes[:, 0], types):
        members = [it for it in ok if it.movement == typ]
        shares = np.array([it.result.segment_percent for it in members if it.result is not None])
        shares = np.vstack([shares, np.nanmean(shares, axis=0)])
        labels = [it.name for it in members] + ["mean"]
        bottom = np.zeros(len(shares))
        for s, name in enumerate(SEGMENT_NAMES):
            vals = np.nan_to_num(shares[:, s])
            ax.bar(range(len(shares)), vals, bottom=bottom, label=name, color=f"C{s}")
            bottom += vals
        ax.set_xticks(range(len(shares)), labels, fontsize=7, rotation=30)
        ax.set_ylabel(f"{typ} share %", fontsize=8)
        ax.set_ylim(0, 100)
    axes[0, 0].legend(fontsize=7, ncol=4, loc="upper center", bbox_to_anchor=(0.5, 1.35))
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out


def plot_assessment(results, path: str | Path) -> Path:
    """PNG of an assessment: per file, the RULA grand score over time with the action levels
    shaded, and beside it the share of time per posture zone for each joint.

    ``results``: (name, :class:`core.assess.Assessment`) pairs."""
    from .assess import ZONE_JOINTS, ZONES

    plt = _pyplot()
    n = len(results)
    fig, axes = plt.subplots(
        n, 2, figsize=(11, 2.8 * n), squeeze=False, gridspec_kw={"width_ratios": [2.2, 1]}
    )
    level_colours = ("#d9f0d3", "#fff2b2", "#fdd0a2", "#fcaeae")
    zone_colours = ("#4daf4a", "#ffbf00", "#e41a1c")
    for row, (name, a) in enumerate(results):
        ax, bx = axes[row]
        t = np.arange(a.frames) / a.rate
        for (lo, hi), col, lvl in zip(
            ((0.5, 2.5), (2.5, 4.5), (4.5, 6.5), (6.5, 7.5)), level_colours, (1, 2, 3, 4)
        ):
            ax.axhspan(lo, hi, color=col, zorder=0, label=f"action level {lvl}")
        ax.step(t, a.rula.grand, where="mid", color="black", lw=1.6, label="RULA grand score")
        ax.set_ylim(0.5, 7.5)
        ax.set_yticks(range(1, 8))
        ax.set_xlabel("time (s)")
        ax.set_ylabel("RULA grand score")
        ax.set_title(Path(str(name)).name, fontsize=10, loc="left")
        if row == 0:
            ax.legend(loc="upper left", fontsize=7, ncol=3, framealpha=0.9)
        shares = a.zones.shares()
        left = np.zeros(len(ZONE_JOINTS))
        for zi, zone in enumerate(ZONES):
            vals = np.array([shares[j][zone] for j in ZONE_JOINTS]) * 100.0
            bx.barh(range(len(ZONE_JOINTS)), vals, left=left, color=zone_colours[zi], label=zone)
            left += vals
        bx.set_yticks(range(len(ZONE_JOINTS)))
        bx.set_yticklabels(ZONE_JOINTS, fontsize=8)
        bx.invert_yaxis()
        bx.set_xlim(0, 100)
        bx.set_xlabel("share of time (%)")
        if row == 0:
            bx.legend(loc="lower center", bbox_to_anchor=(0.5, 1.02), fontsize=7, ncol=3)
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def plot_validation(result: dict, path: str | Path) -> Path:
    """PNG of a cross-validation (``core.validate``): per method, each held-out trial's C1
    (points) and the median (bar); the trial's own fit is the lower bound, a red cross where
    that fit found its criterion chaotic (``own_chaotic``)."""
    from .validate import METHODS

    plt = _pyplot()
    rows = result["held_out"]
    if not rows:
        raise ErgoReachError("no held-out trial to plot")
    fig, ax = plt.subplots(figsize=(8, 3.6))
    chaotic = np.array([bool(r.get("own_chaotic")) for r in rows])
    for j, m in enumerate(METHODS):
        vals = np.array([r["c1"][m] for r in rows])
        ax.bar(j, np.median(vals), color="C7" if m == "own" else "C0", alpha=0.5)
        x = j + (np.linspace(-0.25, 0.25, len(vals)) if len(vals) > 1 else np.zeros(1))
        marked = chaotic if m == "own" else np.zeros(len(vals), dtype=bool)
        ax.plot(x[~marked], vals[~marked], "k.", markersize=4)
        if marked.any():
            ax.plot(x[marked], vals[marked], "rx", markersize=5,
                    label="own fit's criterion chaotic (not learned from)")  # fmt: skip
    if chaotic.any():
        ax.legend(fontsize=8, loc="upper left")
    ax.set_xticks(range(len(METHODS)), METHODS)
    ax.set_ylabel("held-out C1 (deg)")
    s = result["summary"]
    ax.set_title(f"{s['trials']} held-out trials in {s['groups']} groups (bar: median)", fontsize=9)
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out
