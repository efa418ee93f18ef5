"""Loading a trial file into a reach to fit (the readers issue extends the formats)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .criteria import ReachProblem
from .errors import ErgoReachError
from .landmark_csv import read_landmark_csv
from .markers import MeasuredReach, angles_from_landmarks


def load_reach(path: str | Path) -> tuple[np.ndarray, MeasuredReach]:
    """``(times (T,), measured reach)`` from a trial file."""
    p = Path(path)
    if not p.is_file():
        raise ErgoReachError(f"{p}: no such file")
    times, marks = read_landmark_csv(p)
    return times, angles_from_landmarks(marks)


def load_reach_problem(path: str | Path) -> ReachProblem:
    _, reach = load_reach(path)
    return ReachProblem(reach.linkage, reach.theta, reach.hand_path, name=Path(path).stem)
