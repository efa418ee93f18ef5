"""RULA, the Rapid Upper Limb Assessment (McAtamney & Corlett 1993, Applied Ergonomics 24(2),
91-99): the posture scores of Tables A, B and C, typed in once here.

Table A is typed from the paper's Table 1 as it is widely reproduced (the version also found in
independent implementations); A. Hedge's Cornell "RULA Employee Assessment Worksheet" prints
a variant that differs in 31 of its 144 cells (mostly one lower in upper-arm rows 2-4). We
could not read a scan of the 1993 paper here to settle it: check the paper before relying on
single cells. Tables B and C agree with every copy we found.

Indices are the scores themselves (1-based); :func:`table_a` and friends look them up. The
scores the seven-angle model cannot see (wrist, wrist twist, neck, legs, muscle use, force) are
inputs with defaults in :class:`core.assess.RulaDefaults`.
"""

from __future__ import annotations

from .errors import shown

# Table A: upper arm 1-6 x lower arm 1-3 (rows), wrist 1-4 x wrist twist 1-2 (columns).
_TABLE_A = (
    # wrist 1    2       3       4   (each: twist 1, twist 2)
    ((1, 2, 2, 2, 2, 3, 3, 3),   # upper arm 1, lower arm 1
     (2, 2, 2, 2, 3, 3, 3, 3),   #              lower arm 2
     (2, 3, 3, 3, 3, 3, 4, 4)),  #              lower arm 3
    ((2, 3, 3, 3, 3, 4, 4, 4),
     (3, 3, 3, 3, 3, 4, 4, 4),
     (3, 4, 4, 4, 4, 4, 5, 5)),
    ((3, 3, 4, 4, 4, 4, 5, 5),
     (3, 4, 4, 4, 4, 4, 5, 5),
     (4, 4, 4, 4, 4, 5, 5, 5)),
    ((4, 4, 4, 4, 4, 5, 5, 5),
     (4, 4, 4, 4, 4, 5, 5, 5),
     (4, 4, 4, 5, 5, 5, 6, 6)),
    ((5, 5, 5, 5, 5, 6, 6, 7),
     (5, 6, 6, 6, 6, 7, 7, 7),
     (6, 6, 6, 7, 7, 7, 7, 8)),
    ((7, 7, 7, 7, 7, 8, 8, 9),
     (8, 8, 8, 8, 8, 9, 9, 9),
     (9, 9, 9, 9, 9, 9, 9, 9)),
)  # fmt: skip

# Table B: neck 1-6 (rows), trunk 1-6 x legs 1-2 (columns).
_TABLE_B = (
    # trunk 1  2     3     4     5     6   (each: legs 1, legs 2)
    (1, 3, 2, 3, 3, 4, 5, 5, 6, 6, 7, 7),  # neck 1
    (2, 3, 2, 3, 4, 5, 5, 5, 6, 7, 7, 7),  # neck 2
    (3, 3, 3, 4, 4, 5, 5, 6, 6, 7, 7, 7),  # neck 3
    (5, 5, 5, 6, 6, 7, 7, 7, 7, 7, 8, 8),  # neck 4
    (7, 7, 7, 7, 7, 8, 8, 8, 8, 8, 8, 8),  # neck 5
    (8, 8, 8, 8, 8, 8, 8, 9, 9, 9, 9, 9),  # neck 6
)  # fmt: skip

# Table C: score C 1-8+ (rows), score D 1-7+ (columns) -> the grand score.
_TABLE_C = (
    (1, 2, 3, 3, 4, 5, 5),
    (2, 2, 3, 4, 4, 5, 5),
    (3, 3, 3, 4, 4, 5, 6),
    (3, 3, 3, 4, 5, 6, 6),
    (4, 4, 4, 5, 6, 7, 7),
    (4, 4, 5, 6, 6, 7, 7),
    (5, 5, 6, 6, 7, 7, 7),
    (5, 5, 6, 7, 7, 7, 7),
)  # fmt: skip

#: Action levels by grand score: 1-2 acceptable; 3-4 investigate further; 5-6 investigate and
#: change soon; 7 investigate and change immediately.
ACTION_LEVELS = {1: 1, 2: 1, 3: 2, 4: 2, 5: 3, 6: 3, 7: 4}
ACTION_TEXT = {
    1: "acceptable if not kept or repeated for long",
    2: "investigate further; changes may be needed",
    3: "investigate and change soon",
    4: "investigate and change immediately",
}


def _check(name: str, value: int, hi: int) -> int:
    v = int(value)
    if not 1 <= v <= hi:
        raise ValueError(f"RULA {name} score {shown(value)} is outside 1..{hi}")
    return v


def table_a(upper_arm: int, lower_arm: int, wrist: int, wrist_twist: int) -> int:
    """Table A: the arm and wrist posture score."""
    ua, la = _check("upper arm", upper_arm, 6), _check("lower arm", lower_arm, 3)
    w, t = _check("wrist", wrist, 4), _check("wrist twist", wrist_twist, 2)
    return _TABLE_A[ua - 1][la - 1][2 * (w - 1) + (t - 1)]


def table_b(neck: int, trunk: int, legs: int) -> int:
    """Table B: the neck, trunk and legs posture score."""
    n, tr, lg = _check("neck", neck, 6), _check("trunk", trunk, 6), _check("legs", legs, 2)
    return _TABLE_B[n - 1][2 * (tr - 1) + (lg - 1)]


def table_c(score_c: int, score_d: int) -> int:
    """Table C: the grand score from score C (A + muscle + force; 8 and above read as 8) and
    score D (B + muscle + force; 7 and above read as 7)."""
    c, d = int(score_c), int(score_d)
    if c < 1 or d < 1:
        raise ValueError(f"RULA scores C={shown(score_c)}, D={shown(score_d)} must be at least 1")
    return _TABLE_C[min(c, 8) - 1][min(d, 7) - 1]


def action_level(grand: int) -> int:
    return ACTION_LEVELS[max(1, min(int(grand), 7))]
