"""The four-link, seven-angle linkage of Zhang & Chaffin (1996) and its anthropometry.

Links (MODEL.md section 1): torso L5/S1 -> suprasternale (``l1``), clavicle suprasternale ->
right acromion (``l2``, at the fixed angle ``alpha`` to the torso long axis), upper arm acromion
-> elbow (``l3``), forearm elbow -> wrist (``l4``). Lengths in metres, ``alpha`` in radians.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from .errors import LinkageError, real_number, shown

#: Plausible range for any link length, metres (children to the tallest adults, with margin).
LENGTH_RANGE_M = (0.02, 1.2)
#: Plausible range for ``alpha``: the clavicle points sideways, never along the torso.
ALPHA_RANGE_RAD = (math.radians(30.0), math.radians(150.0))
#: Statures accepted by :meth:`Linkage.from_stature`, metres.
STATURE_RANGE_M = (1.0, 2.3)

# Segment lengths as fractions of stature.
#
# Torso (l1): de Leva (1996), "Adjustments to Zatsiorsky-Seluyanov's segment inertia
# parameters", J. Biomech. 29(9):1223-1230, Table 1: upper (suprasternale-xiphoid), middle
# (xiphoid-omphalion) and lower (omphalion-mid hip joint centre) trunk lengths, males
# 170.7/215.5/145.7 mm at stature 1741 mm, females 142.5/205.3/181.5 mm at 1735 mm. The model's
# L5/S1 is the ASIS midpoint, which we place halfway down the lower trunk (our assumption; the
# ASIS lie between the navel and the hip joint centres).
# Clavicle (l2): half the biacromial breadth, ANSUR 1988 means (men 397 mm at 1756 mm stature,
# women 363 mm at 1629 mm): 0.113 H and 0.111 H.
# Upper arm (l3) and forearm (l4): Drillis & Contini (1966), as tabulated in Winter,
# "Biomechanics and Motor Control of Human Movement" (Fig. 4.1) and Chaffin & Andersson,
# "Occupational Biomechanics": 0.186 H and 0.146 H, the same for both sexes.
_PROPORTIONS = {
    "MALE": {
        "l1": (170.7 + 215.5 + 145.7 / 2.0) / 1741.0,
        "l2": 397.0 / 1756.0 / 2.0,
        "l3": 0.186,
        "l4": 0.146,
    },
    "FEMALE": {
        "l1": (142.5 + 205.3 + 181.5 / 2.0) / 1735.0,
        "l2": 363.0 / 1629.0 / 2.0,
        "l3": 0.186,
        "l4": 0.146,
    },
}
#: Stature by sex in the 2012 U.S. Army Anthropometric Survey (ANSUR II; Gordon et al. 2014,
#: NATICK/TR-15/007): mean and standard deviation, metres (men 1,756.2 +- 68.6 mm, women
#: 1,628.5 +- 64.2 mm). A percentile's stature is the normal quantile; the survey's own 5th
#: female / 50th / 95th male statures (1.525, 1.755, 1.870 m) agree to 3 mm.
ANSUR_II_STATURE_M = {"MALE": (1.7562, 0.0686), "FEMALE": (1.6285, 0.0642)}


def stature_at_percentile(sex: str, percentile: float) -> float:
    """The stature (m) of the ``percentile`` (1-99) of ``sex`` in ANSUR II (normal quantile)."""
    from scipy.stats import norm

    key = str(sex).upper()
    if key not in ANSUR_II_STATURE_M:
        raise LinkageError(f"sex={sex!r} is not one of {', '.join(ANSUR_II_STATURE_M)}")
    if not (real_number(percentile) and 1.0 <= percentile <= 99.0):
        raise LinkageError(f"percentile={shown(percentile)} must be a number from 1 to 99")
    mean, sd = ANSUR_II_STATURE_M[key]
    return float(mean + sd * norm.ppf(float(percentile) / 100.0))


#: Default clavicle angle: the acromion slightly above the suprasternale when upright.
DEFAULT_ALPHA_RAD = math.radians(95.0)
SEXES = tuple(_PROPORTIONS)


@dataclass(frozen=True)
class Linkage:
    """Link lengths ``l1..l4`` in metres and the clavicle angle ``alpha`` in radians."""

    l1: float
    l2: float
    l3: float
    l4: float
    alpha: float = DEFAULT_ALPHA_RAD

    def __post_init__(self) -> None:
        lo, hi = LENGTH_RANGE_M
        for name in ("l1", "l2", "l3", "l4", "alpha"):  # NumPy's numbers kept as Python's
            if real_number(getattr(self, name)):
                object.__setattr__(self, name, float(getattr(self, name)))
        for name in ("l1", "l2", "l3", "l4"):
            value = getattr(self, name)
            if not real_number(value) or not math.isfinite(value):
                raise LinkageError(
                    f"link length {name}={shown(value)} must be a finite number of metres"
                )
            if not lo <= value <= hi:
                raise LinkageError(
                    f"link length {name}={value:.4g} m is outside the allowed {lo}-{hi} m "
                    "(lengths are in metres: did you pass millimetres?)"
                )
        a_lo, a_hi = ALPHA_RANGE_RAD
        if not real_number(self.alpha) or not a_lo <= self.alpha <= a_hi:
            raise LinkageError(
                f"alpha={shown(self.alpha)} rad is outside {a_lo:.3f}-{a_hi:.3f} rad "
                f"({math.degrees(a_lo):.0f}-{math.degrees(a_hi):.0f} deg; alpha is in radians)"
            )

    @classmethod
    def from_stature(cls, stature: float, sex: str = "MALE", alpha: float | None = None) -> Linkage:
        """Linkage scaled from stature (m) and sex (``'MALE'`` or ``'FEMALE'``).

        Proportions: de Leva (1996) for the torso, ANSUR (1988) biacromial breadth for the
        clavicle, Drillis & Contini (1966) for the arm; see the module source for the numbers.
        """
        key = str(sex).upper()
        if key not in _PROPORTIONS:
            raise LinkageError(f"sex={sex!r} is not one of {', '.join(SEXES)}")
        lo, hi = STATURE_RANGE_M
        if not real_number(stature) or not lo <= stature <= hi:
            raise LinkageError(
                f"stature={shown(stature)} m is outside {lo}-{hi} m (stature is in metres)"
            )
        p = _PROPORTIONS[key]
        return cls(
            l1=p["l1"] * stature,
            l2=p["l2"] * stature,
            l3=p["l3"] * stature,
            l4=p["l4"] * stature,
            alpha=DEFAULT_ALPHA_RAD if alpha is None else alpha,
        )

    @classmethod
    def from_percentile(cls, sex: str, percentile: float, alpha: float | None = None) -> Linkage:
        """The linkage of the ``percentile`` of ``sex`` by stature (ANSUR II), its segments in
        the proportions of :meth:`from_stature` (not the survey's own segment percentiles)."""
        return cls.from_stature(stature_at_percentile(sex, percentile), sex, alpha)

    @property
    def arm_length(self) -> float:
        """Acromion to wrist with the elbow straight, metres."""
        return self.l3 + self.l4

    @property
    def max_reach(self) -> float:
        """Largest possible distance of the wrist from L5/S1, metres.

        The acromion lies at a fixed distance from L5/S1 (torso and clavicle are rigid with
        respect to each other up to the twist about the torso axis), and the straight arm adds
        ``l3 + l4``.
        """
        acromion = math.sqrt(
            self.l1**2 + self.l2**2 + 2.0 * self.l1 * self.l2 * math.cos(self.alpha)
        )
        return acromion + self.l3 + self.l4

    def as_dict(self) -> dict[str, float]:
        """The link lengths (m) and alpha (rad) as plain Python floats."""
        return {k: float(getattr(self, k)) for k in ("l1", "l2", "l3", "l4", "alpha")}


# The grip point: where on the hand a target is reached. The hand is rigid with the forearm
# (MODEL.md section 1), so a point on it lies on the forearm's line beyond the wrist, and
# reaching it is reaching with a forearm lengthened by the offset.
#
# Hand length (wrist crease to the tip of the middle finger): Drillis & Contini (1966),
# 0.108 H, against 0.146 H for the forearm, so 0.108 / 0.146 of l4. The palm centre is our
# estimate: the palm takes a little over half the hand length (about 0.57 with ANSUR's palm
# and hand lengths), its centre half way along it, 0.3 of the hand length from the wrist.
HAND_PER_FOREARM = 0.108 / 0.146
GRIP_FRACTION = {"wrist": 0.0, "palm": 0.3, "fingertips": 1.0}
GRIPS = tuple(GRIP_FRACTION)


def hand_length(linkage: Linkage) -> float:
    """Wrist to fingertips, metres (Drillis & Contini proportions from the forearm)."""
    return HAND_PER_FOREARM * linkage.l4


def grip_offset(linkage: Linkage, grip: str) -> float:
    """Distance (m) of the grip point ``'wrist'``, ``'palm'`` or ``'fingertips'`` beyond the
    wrist along the hand."""
    key = str(grip).strip().lower()
    if key not in GRIP_FRACTION:
        raise LinkageError(f"grip {grip!r} is not one of {', '.join(GRIPS)}")
    return GRIP_FRACTION[key] * hand_length(linkage)


def grip_linkage(linkage: Linkage, grip: str) -> Linkage:
    """The linkage whose end point is the grip point: the forearm lengthened by the offset.

    Its wrist position and Jacobian are the grip point's; the angles mean the same."""
    offset = grip_offset(linkage, grip)
    return linkage if offset == 0.0 else replace(linkage, l4=linkage.l4 + offset)
