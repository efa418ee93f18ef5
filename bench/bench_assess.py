"""Assessment speed, side by side in one run: RULA and zones for 25 and 250 frames, and reach
envelopes (20,000 sampled postures, the farthest grip point solved in 1000 directions, convex
hull and forward reach), torso still and free.
Medians of repeated runs (target: an envelope under 2 s)."""

from __future__ import annotations

import sys
from functools import partial
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench_core import median_time

from core import Linkage
from core.assess import assess
from core.envelope import reach_envelope
from core.rom import default_rom


def main() -> None:
    L = Linkage.from_stature(1.75)
    rom = default_rom()
    rng = np.random.default_rng(0)
    lo, hi = np.array(rom.lower), np.array(rom.upper)
    rows = []
    for frames in (25, 250):
        theta = lo + (hi - lo) * rng.random((frames, 7))
        rows.append(
            (f"assess {frames} frames (RULA + zones)", median_time(partial(assess, L, theta), 21))
        )
    for torso in ("still", "free"):
        run = partial(reach_envelope, L, rom, torso, "palm", 20000, 0)
        rows.append((f"envelope, torso {torso}, 20000 samples", median_time(run, 7)))
    print("median wall time, ms (2-core machine; compare within the table)")
    for name, t in rows:
        print(f"{name:<40} {t * 1e3:9.2f}")


if __name__ == "__main__":
    main()
