"""Fitting the weights to a measured reach.

Two methods:

* :func:`anneal`: simulated annealing exactly as the paper's Appendix B (MODEL.md section 5),
  every constant a parameter with the paper's value as its default;
* :func:`fit_fast`: a screen of many candidates evaluated at once, then local solves of the
  criterion itself from the best distinct ones, with the exact derivatives of the recursion
  (``core.sensitivity``). The paper held that gradient methods do not apply; they do, since
  C1 and C3 are means of absolute residuals of a smooth function of the weights (C2 too, one
  step at a time).

Only weight ratios matter. :class:`Scenario` says which angles share a weight (the paper's four
segment weights, seven per-angle weights, or any grouping), which are held still (infinite
weight: the angle never moves) and which groups have a fixed, not fitted, weight.
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import differential_evolution, least_squares, minimize
from scipy.stats import qmc

from .criteria import CRITERIA, PAPER_THRESHOLDS, ReachProblem
from .errors import FitError, shown
from .kinematics import SEGMENT_NAMES, SEGMENT_OF_ANGLE
from .predict import MIN_FREE, expand_weights
from .sensitivity import (
    one_step_batch,
    open_loop_batch,
    open_loop_sensitivity,
    open_loop_sensitivity_batch,
    step_derivatives,
)

#: Largest ratio between two fitted weights in :func:`fit_fast` (documented range 1:1000).
RATIO_RANGE = 1000.0
#: A weight whose doubling or halving changes the criterion by less than this (degrees), or
#: by less than 1% of it, is reported as not identified.
SENSITIVITY_DEG = 0.01
_DEG = 180.0 / math.pi

#: ``progress(fraction 0..1, best criterion) -> stop?``
Progress = Callable[[float, float], bool]
Callback = Callable[[int, NDArray[np.float64], float], bool]


@dataclass(frozen=True)
class Scenario:
    """Which weight each of the seven angles uses.

    ``groups[i]`` is the group index of angle i, or ``-1`` for an angle held still (infinite
    weight). ``fixed`` maps a group to a weight that is not fitted. ``names`` label the groups.
    """

    groups: tuple[int, ...]
    names: tuple[str, ...]
    fixed: Mapping[int, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if len(self.groups) != 7:
            raise FitError(
                f"a scenario assigns a group to each of 7 angles, got {len(self.groups)}"
            )
        used = sorted({g for g in self.groups if g >= 0})
        if used != list(range(len(self.names))):
            raise FitError(
                f"groups {self.groups} must number 0..{len(self.names) - 1} (one per name in "
                f"{self.names}), with -1 for a held angle"
            )
        for g, w in self.fixed.items():
            if g not in used or not (w > 0 and math.isfinite(w)):
                raise FitError(
                    f"fixed weight {g}={shown(w)}: need a group index in {used} and a positive weight"
                )
        if not self.free_groups:
            raise FitError("nothing to fit: every group is held or fixed")
        free = sum(g >= 0 for g in self.groups)
        if free < MIN_FREE:
            raise FitError(
                f"groups {self.groups} hold {7 - free} of the 7 angles (-1): at least {MIN_FREE} "
                "must be free, as the hand's step has three components"
            )

    @classmethod
    def four(cls) -> Scenario:
        """The paper's segment weights (eq. 14): torso, clavicle, upper arm, forearm."""
        return cls(SEGMENT_OF_ANGLE, SEGMENT_NAMES)

    @classmethod
    def seven(cls) -> Scenario:
        return cls((0, 1, 2, 3, 4, 5, 6), tuple(f"theta{i}" for i in range(1, 8)))

    @classmethod
    def parse(cls, spec: str | int | Scenario) -> Scenario:
        """``4``, ``7``, or a grouping like ``"0,0,1,2,2,3,-1"`` (-1 holds that angle still)."""
        if isinstance(spec, Scenario):
            return spec
        text = str(spec).strip()
        if text == "4":
            return cls.four()
        if text == "7":
            return cls.seven()
        try:
            groups = tuple(int(v) for v in text.split(","))
        except ValueError:
            raise FitError(
                f"scenario {spec!r}: use 4, 7 or seven comma-separated group numbers"
            ) from None
        n = max(groups) + 1 if groups else 0
        missing = sorted(set(range(n)) - set(groups))
        if len(groups) == 7 and missing and min(groups) >= -1:
            raise FitError(
                f"scenario {spec!r}: the groups are numbered from 0 with none left out (group "
                f"{', '.join(map(str, missing))} has no angle), e.g. 0,0,1,2,2,3,3; -1 holds an "
                "angle still"
            )
        return cls(groups, tuple(f"group{g}" for g in range(n)))

    @property
    def free_groups(self) -> tuple[int, ...]:
        return tuple(g for g in range(len(self.names)) if g not in self.fixed)

    def weights7(self, group_weights: ArrayLike) -> NDArray[np.float64]:
        """Per-angle weights (7,) from one weight per group; held angles get ``inf``."""
        gw = np.asarray(group_weights, dtype=float)
        return np.array([gw[g] if g >= 0 else math.inf for g in self.groups])

    def q(self, group_weights: ArrayLike) -> tuple[float, ...]:
        """``1 / w**2`` per angle, normalised to a largest value of 1; 0 for held angles."""
        w7 = self.weights7(group_weights)
        wmin = np.min(w7[np.isfinite(w7)])
        return tuple(float(0.0 if math.isinf(w) else (wmin / w) ** 2) for w in w7)

    def full(self, free: ArrayLike) -> NDArray[np.float64]:
        """Group weights from the free ones, with the fixed ones filled in."""
        out = np.empty(len(self.names))
        out[list(self.free_groups)] = np.asarray(free, dtype=float)
        for g, w in self.fixed.items():
            out[g] = w
        return out


def segment_percent(weights7: ArrayLike) -> NDArray[np.float64]:
    """Each segment's share of the total weight, percent (Figure 10).

    A segment's weight is the mean of its angles' weights (the same for the four-parameter
    scenario). Held angles are left out; a segment with every angle held gets NaN.
    """
    w = np.asarray(weights7, dtype=float)
    finite = w[np.isfinite(w)]
    if finite.size:
        w = w / finite.max()  # only ratios matter: weights of 1e308 summed to inf
    seg = np.full(4, np.nan)
    for s in range(4):
        vals = [w[i] for i in range(7) if SEGMENT_OF_ANGLE[i] == s and math.isfinite(w[i])]
        if vals:
            seg[s] = float(np.mean(vals))
    return 100.0 * seg / np.nansum(seg)


@dataclass(frozen=True)
class FitResult:
    """The outcome of a fit.

    ``weights`` (7,) per-angle weights scaled so that the smallest finite one is 1 (``inf`` for
    held angles); ``segment_percent`` (4,) torso, clavicle, upper arm, forearm (Figure 10);
    ``value`` the fitted criterion in degrees; ``criteria`` all three for these weights.
    """

    weights: NDArray[np.float64]
    segment_percent: NDArray[np.float64]
    criterion: str
    value: float
    criteria: dict[str, float]
    method: str
    seed: int | None
    iterations: int
    evaluations: int
    exit_reason: str
    elapsed_s: float
    scenario: Scenario
    accepted: int = 0
    accepted_worse: int = 0
    starts: tuple[dict, ...] = ()
    spread_percent: NDArray[np.float64] | None = None
    identifiable: bool = True
    on_bound: tuple[str, ...] = ()
    unidentified: tuple[str, ...] = ()
    notes: tuple[str, ...] = ()
    history: dict[str, NDArray[np.float64]] | None = None
    #: Only one of several starts reached the optimum: a better one may exist.
    possibly_local: bool = False
    #: How much moving one weight by about 2% raises the criterion, relative to it (the
    #: largest over the free weights, either way; :data:`SHARP_STEP`); NaN where not measured.
    #: Above :data:`SHARP` the optimum is a needle of a chaotic criterion (see fit_fast).
    sharpness: float = math.nan

    @property
    def chaotic(self) -> bool:
        """The fit found its criterion chaotic (its note, :data:`CHAOS_NOTE`, says so): the
        optimum is a needle, and its weights predict no other reach."""
        return any(n.startswith(CHAOS_NOTE) for n in self.notes)

    @classmethod
    def from_weights(
        cls, problem: Problems, weights: ArrayLike, criterion: str = "C1", method: str = "given"
    ) -> FitResult:
        """A result for weights already known (4 segment or 7 per-angle; no fit is run): its
        criteria on ``problem``, for plots, reports and stored strategies."""
        w7 = expand_weights(weights)
        sc = Scenario.seven()
        held = ~np.isfinite(w7)
        if np.any(held):
            groups = tuple(-1 if h else i for i, h in enumerate(held))
            free = [i for i in range(7) if not held[i]]
            sc = Scenario(
                tuple(-1 if g < 0 else free.index(g) for g in groups),
                tuple(f"theta{i + 1}" for i in free),
            )
            w7 = w7[free]
        problems = _as_problems(problem)
        q = sc.q(w7)
        value = float(np.mean([_criterion_q(p, criterion, q) for p in problems]))
        return _finish(
            problem, sc, criterion, w7, value, method, None, 0, 0, "given", time.perf_counter()
        )

    def as_dict(self) -> dict:
        """A JSON-ready summary (``inf``/``nan`` become ``None``)."""

        def clean(v):
            if isinstance(v, np.ndarray):
                return [clean(x) for x in v.tolist()]
            if isinstance(v, list | tuple):
                return [clean(x) for x in v]
            if isinstance(v, dict):
                return {k: clean(x) for k, x in v.items()}
            if isinstance(v, float) and not math.isfinite(v):
                return None
            return v

        out = {
            "weights": self.weights,
            "segment_percent": self.segment_percent,
            "criteria": self.criteria,
            "criterion": self.criterion,
            "value": self.value,
            "method": self.method,
            "seed": self.seed,
            "iterations": self.iterations,
            "evaluations": self.evaluations,
            "exit_reason": self.exit_reason,
            "elapsed_s": self.elapsed_s,
            "scenario": {"groups": list(self.scenario.groups), "names": list(self.scenario.names)},
            "accepted": self.accepted,
            "accepted_worse": self.accepted_worse,
            "identifiable": self.identifiable,
            "on_bound": list(self.on_bound),
            "unidentified": list(self.unidentified),
            "notes": list(self.notes),
            "possibly_local": self.possibly_local,
            "sharpness": self.sharpness,
        }
        if self.starts:
            out["starts"] = list(self.starts)
            out["spread_percent"] = self.spread_percent
        return clean(out)


Problems = ReachProblem | Sequence[ReachProblem]


def _as_problems(problem: Problems) -> list[ReachProblem]:
    problems = [problem] if isinstance(problem, ReachProblem) else list(problem)
    if not problems:
        raise FitError("nothing to fit: no trials given")
    for p in problems:
        if not isinstance(p, ReachProblem):
            raise FitError(f"a fit takes reach problems, got {type(p).__name__}")
    return problems


class _Objective:
    """Criterion values for group weights, counting evaluations.

    For several problems (a pooled fit) the criterion is the mean of their criteria, and the
    residuals of problem p are scaled by ``M / (n m_p)`` (``M`` residuals in all, ``m_p`` its
    own, ``n`` problems) so that the mean |residual| is still the criterion."""

    def __init__(self, problem: Problems, scenario: Scenario, criterion: str) -> None:
        if criterion not in CRITERIA:
            raise FitError(f"criterion {criterion!r} is not one of {', '.join(CRITERIA)}")
        self.problems = _as_problems(problem)
        self.problem = self.problems[0]
        self.scenario = scenario
        self.criterion = criterion
        self.evaluations = 0
        sizes = [_residual_count(p, criterion) for p in self.problems]
        total = sum(sizes)
        #: The factor each problem's residuals carry (1 for a single problem).
        self.scales = [total / (len(sizes) * m) for m in sizes]

    def value(self, group_weights: ArrayLike) -> float:
        self.evaluations += 1
        q = self.scenario.q(group_weights)
        return float(np.mean([_criterion_q(p, self.criterion, q) for p in self.problems]))

    def residuals(self, group_weights: ArrayLike) -> NDArray[np.float64]:
        """Signed angle errors (degrees) whose mean absolute value is the criterion."""
        self.evaluations += 1
        q = self.scenario.q(group_weights)
        parts = []
        for p, scale in zip(self.problems, self.scales):
            if self.criterion == "C2":
                r = np.array(p.one_step_increments(q)) - np.diff(p.theta, axis=0)
            else:
                pred = np.array(p.open_loop_q(q))
                r = pred[-1:] - p.theta[-1:] if self.criterion == "C3" else pred[1:] - p.theta[1:]
            parts.append(r.ravel() * (_DEG * scale))
        r = np.concatenate(parts)
        return np.where(np.isfinite(r), r, 1e6)


def _residual_count(p: ReachProblem, criterion: str) -> int:
    return 7 if criterion == "C3" else 7 * (p.frames - 1)


def _criterion_q(p: ReachProblem, criterion: str, q: tuple[float, ...]) -> float:
    if criterion == "C2":
        return p.c2(q)
    c1, c3 = p.c1_c3(q)
    return c1 if criterion == "C1" else c3


def _finish(
    problem: Problems,
    scenario: Scenario,
    criterion: str,
    group_weights: ArrayLike,
    value: float,
    method: str,
    seed: int | None,
    iterations: int,
    evaluations: int,
    exit_reason: str,
    t0: float,
    **extra,
) -> FitResult:
    w7 = scenario.weights7(group_weights)
    w7 = w7 / np.min(w7[np.isfinite(w7)])
    q = scenario.q(group_weights)
    problems = _as_problems(problem)
    crit = {c: float(np.mean([_criterion_q(p, c, q) for p in problems])) for c in CRITERIA}
    return FitResult(
        weights=w7,
        segment_percent=segment_percent(w7),
        criterion=criterion,
        value=value,
        criteria=crit,
        method=method,
        seed=seed,
        iterations=iterations,
        evaluations=evaluations,
        exit_reason=exit_reason,
        elapsed_s=time.perf_counter() - t0,
        scenario=scenario,
        **extra,
    )


def _rng(seed: int | np.random.Generator | None) -> tuple[np.random.Generator, int | None]:
    if isinstance(seed, np.random.Generator):
        return seed, None
    return np.random.default_rng(seed), seed


def _start_weights(scenario: Scenario, x0: ArrayLike | None) -> NDArray[np.float64]:
    if x0 is None:
        return np.ones(len(scenario.free_groups))
    x = np.asarray(x0, dtype=float).ravel()
    n = len(scenario.names)
    if x.shape == (n,):
        x = x[list(scenario.free_groups)]
    if x.shape != (len(scenario.free_groups),) or not np.all(x > 0):
        raise FitError(
            f"start weights need {len(scenario.free_groups)} positive values (one per free group "
            f"of {scenario.names}), got {np.asarray(x0).tolist()}"
        )
    return x


#: The paper's iteration limit for the annealing (Appendix B).
ANNEAL_ITERATIONS = 2000


def anneal(
    problem: Problems,
    criterion: str = "C3",
    scenario: Scenario | str | int = "4",
    *,
    x0: ArrayLike | None = None,
    rng: int | np.random.Generator | None = 0,
    t0: float = 20.0,
    heating: float = 2.0,
    cooling: float = 0.99,
    step: float = 0.5,
    max_iterations: int = ANNEAL_ITERATIONS,
    threshold: float | None = None,
    early_stop: bool = True,
    t_exit: float = 1e-12,
    min_weight: float = 1e-3,
    callback: Callback | None = None,
    record: bool = False,
) -> FitResult:
    """Simulated annealing as the paper's Appendix B (for maximisation of V = -criterion).

    Step 1: T = ``t0``, X = ``x0`` (default equal weights), V = f(X). Step 2: i += 1; stop when
    i = ``max_iterations``. Step 3: candidate X + U(-``step``, ``step``) per free weight
    (a weight that would fall below ``min_weight`` is reflected back above it), accepted with
    P = min(1, exp((Vc - V) / T)). Step 4: count accepted and accepted-worse candidates (worse
    than the current V before acceptance: the printed "Vcand < X" means Vcand < V); keep the
    best. Step 5: after two worse candidates have been accepted, heating stops; T is multiplied by
    ``heating`` while heating, by ``cooling`` after; stop when T < ``t_exit`` or, with
    ``early_stop``, when the best criterion is below ``threshold`` (the paper's 0.8 deg for C1
    and C3, 0.2 deg/frame for C2).

    ``callback(iteration, best_group_weights, best_value)`` is called every iteration; returning
    True stops the run (exit reason ``'callback'``). ``record`` keeps, per iteration, the
    temperature after the update, the current and best criterion and the count of accepted worse
    candidates in ``history``.
    """
    start = time.perf_counter()
    sc = Scenario.parse(scenario)
    obj = _Objective(problem, sc, criterion)
    gen, seed = _rng(rng)
    if threshold is None:
        threshold = PAPER_THRESHOLDS[criterion]
    if not (t0 > 0 and heating >= 1.0 and 0 < cooling < 1 and step > 0 and max_iterations >= 1):
        raise FitError(
            "anneal needs t0 > 0, heating >= 1, 0 < cooling < 1, step > 0, max_iterations >= 1"
        )
    X = _start_weights(sc, x0)
    V = -obj.value(sc.full(X))
    X_best, V_best = X.copy(), V
    T = t0
    i = 0
    n_acpt = n_wacpt = 0
    heating_on = heating > 1.0
    exit_reason = "max_iterations"
    hist: dict[str, list[float]] = {
        "temperature": [],
        "value": [],
        "best": [],
        "accepted_worse": [],
    }
    while True:
        i += 1
        if i >= max_iterations:
            break
        u = gen.uniform(-step, step, X.shape)
        cand = X + u
        low = cand < min_weight
        cand[low] = 2.0 * min_weight - cand[low]
        V_cand = -obj.value(sc.full(cand))
        with np.errstate(over="ignore"):
            P = 1.0 if V_cand >= V else math.exp((V_cand - V) / T)
        if gen.random() < P:
            n_acpt += 1
            if V_cand < V:
                n_wacpt += 1
            X, V = cand, V_cand
        if V_cand > V_best:
            X_best, V_best = cand.copy(), V_cand
        if n_wacpt >= 2:
            heating_on = False
        T = T * heating if heating_on else T * cooling
        if record:
            hist["temperature"].append(T)
            hist["value"].append(-V)
            hist["best"].append(-V_best)
            hist["accepted_worse"].append(n_wacpt)
        if callback is not None and callback(i, sc.full(X_best), -V_best):
            exit_reason = "callback"
            break
        if T < t_exit:
            exit_reason = "temperature"
            break
        if early_stop and -V_best < threshold:
            exit_reason = "threshold"
            break
    history = {k: np.array(v) for k, v in hist.items()} if record else None
    return _finish(
        problem,
        sc,
        criterion,
        sc.full(X_best),
        -V_best,
        "anneal",
        seed,
        i,
        obj.evaluations,
        exit_reason,
        start,
        accepted=n_acpt,
        accepted_worse=n_wacpt,
        history=history,
    )


def _log_bounds(sc: Scenario, ratio_range: float) -> tuple[NDArray, NDArray, list[float]]:
    """Bounds of the free log-weights, and the logs of the fixed weights.

    Every weight stays within ``ratio_range`` of every other; fixed weights set the scale, so
    the free ones must stay within the range of them."""
    if not ratio_range > 1:
        raise FitError(f"ratio_range must exceed 1, got {ratio_range}")
    k = len(sc.free_groups)
    hi = math.log(ratio_range)
    fixed_logs = [math.log(w) for w in sc.fixed.values()]
    if fixed_logs:
        centre = float(np.mean(fixed_logs))
        return np.full(k, centre - hi / 2), np.full(k, centre + hi / 2), fixed_logs
    return np.zeros(k), np.full(k, hi), fixed_logs


def _prior_log(sc: Scenario, prior: ArrayLike | None, prior_strength: float) -> NDArray | None:
    """The prior's free log-weights in the scenario's groups, or None without a prior."""
    if prior is None or prior_strength <= 0:
        return None
    pw = np.asarray(prior, dtype=float).ravel()
    if pw.shape == (4,) and len(sc.names) != 4:
        pw = expand_weights(pw)  # segment weights to per-angle weights
    if pw.shape == (7,) and len(sc.names) != 7:
        # per-angle weights to the scenario's groups: the mean within each group
        groups = range(len(sc.names))
        pw = np.array([np.mean(pw[[i for i in range(7) if sc.groups[i] == g]]) for g in groups])
    if pw.shape != (len(sc.names),) or not np.all(pw > 0):
        raise FitError(f"prior needs {len(sc.names)} positive weights for groups {sc.names}")
    return np.log(pw[list(sc.free_groups)])


#: The reweighting floor, as a fraction of the mean |error|: first and last (see descend).
EPS_START, EPS_END, EPS_SHRINK = 0.5, 1e-4, 0.25
#: Candidates fewer than this are screened one by one (see :meth:`_FastObjective.screen`).
SCALAR_BELOW = 12


def _exact(problems: Sequence[ReachProblem], derivatives: str = "exact") -> bool:
    """Whether :func:`fit_fast` takes the exact derivatives' path: asked to, and no range of
    motion (the sensitivities know no active set)."""
    return derivatives == "exact" and all(p.limits is None for p in problems)


def _local_solves(problem: Problems, starts: int, derivatives: str = "exact") -> int:
    """How many local solves :func:`fit_fast` makes before any population search: the
    ``starts``, and on the exact path with more than one start the extra one
    (:data:`NEAR_APART`)."""
    return starts + (starts > 1 and _exact(_as_problems(problem), derivatives))


class _FastObjective:
    """The fast fitter's objective on the free log-weights ``x``: the penalised criterion, the
    residuals and their exact Jacobian (``core.sensitivity``), a batched screen of many
    candidates, the local solve, and the older least-squares solve and Nelder-Mead polish that
    fits within a range of motion still use (its steps have no closed-form derivative)."""

    def __init__(
        self,
        obj: _Objective,
        sc: Scenario,
        lo: NDArray,
        hi: NDArray,
        fixed_logs: list[float],
        prior_log: NDArray | None,
        prior_strength: float,
        polish: bool,
    ) -> None:
        self.obj, self.sc, self.lo, self.hi = obj, sc, lo, hi
        self.fixed_logs, self.prior_log, self.prior_strength = fixed_logs, prior_log, prior_strength
        self.polish_on = polish
        self.k = len(lo)
        self.size = len(obj.residuals(self.weights((lo + hi) / 2)))
        free = sc.free_groups
        #: (7, k): angle i's log-weight moves with free parameter j
        self.groups = np.array([[1.0 if g == f else 0.0 for f in free] for g in sc.groups])
        self.exact = _exact(obj.problems)

    def weights(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        return self.sc.full(np.exp(x))

    def sampled(self) -> _FastObjective | None:
        """The same objective (bounds, prior) on the problems sampled every few frames
        (:func:`_coarse_problems`), or None where they are not."""
        few = _coarse_problems(self.obj.problems, self.obj.criterion)
        if few is None:
            return None
        obj = _Objective(few, self.sc, self.obj.criterion)
        return _FastObjective(obj, self.sc, self.lo, self.hi, self.fixed_logs, self.prior_log,
                              self.prior_strength, self.polish_on)  # fmt: skip

    def _prior_gap(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """The centred log-weights' gap to the prior's, for x (k,) or row by row for (N, k)."""
        assert self.prior_log is not None
        return (x - x.mean(axis=-1, keepdims=True)) - (self.prior_log - self.prior_log.mean())

    def _prior_term(self, x: NDArray[np.float64]) -> float:
        if self.prior_log is None:
            return 0.0
        return float(np.sum((self.prior_strength * self._prior_gap(x)) ** 2))

    def residuals(self, x: NDArray[np.float64], with_prior: bool) -> NDArray[np.float64]:
        r = self.obj.residuals(self.weights(x)) / math.sqrt(self.size)
        mid = np.mean((self.lo + self.hi) / 2)
        extra = [1e-3 * (np.mean(x) - mid)] if not self.fixed_logs else []
        if with_prior and self.prior_log is not None:
            extra.extend(self.prior_strength * self._prior_gap(x))
        return np.concatenate([r, extra]) if extra else r

    def penalised(self, x: NDArray[np.float64], with_prior: bool) -> float:
        xc = np.clip(x, self.lo, self.hi)
        v = self.obj.value(self.weights(xc))
        return v + self._prior_term(xc) if with_prior else v

    # -- the exact path: screen, residuals with their Jacobian, iteratively reweighted solve --

    def _q_batch(self, X: NDArray[np.float64]) -> NDArray[np.float64]:
        """``q = 1/w^2`` (M, 7) for candidates X (M, k); 0 for held angles."""
        weights = np.empty((len(X), len(self.sc.names)))  # self.weights row by row
        weights[:, list(self.sc.free_groups)] = np.exp(X)
        for g, fixed in self.sc.fixed.items():
            weights[:, g] = fixed
        w = np.log(weights)
        z = np.where(np.array(self.sc.groups) >= 0, w[:, np.maximum(self.sc.groups, 0)], np.inf)
        z = z - np.min(np.where(np.isfinite(z), z, np.inf), axis=1, keepdims=True)
        return np.exp(-2.0 * z)

    def screen(self, X: NDArray[np.float64], with_prior: bool = True) -> NDArray[np.float64]:
        """The penalised criterion of each candidate X (M, k), all at once (the mean |error|
        of :meth:`forward_batch`: its scaling makes that the mean of the problems' criteria).
        A few candidates are evaluated one by one: below :data:`SCALAR_BELOW` of them the
        scalar recursion costs less than numpy's per-call cost of a batch."""
        if len(X) < SCALAR_BELOW:
            return np.array([self.penalised(x, with_prior) for x in X], dtype=float)
        r, _ = self.forward_batch(X)
        v = np.mean(np.abs(r), axis=1)
        v = np.where(np.isfinite(v), v, np.inf)
        if with_prior and self.prior_log is not None:
            v = v + np.array([self._prior_term(x) for x in X])
        return v

    def forward(self, x: NDArray[np.float64]) -> tuple[NDArray, list[NDArray | None]]:
        """Signed errors r (m,) in degrees whose mean |r| is the criterion, and (for C1 and
        C3) each problem's predicted trajectory (T, 7) the Jacobian needs."""
        q = self.sc.q(self.weights(x))
        self.obj.evaluations += 1
        parts, paths = [], []
        for p, scale in zip(self.obj.problems, self.obj.scales):
            th = None
            if self.obj.criterion == "C2":
                r = np.array(p.one_step_increments(q)) - np.diff(p.theta, axis=0)
            else:
                th = np.array(p.open_loop_q(q))
                last = self.obj.criterion == "C3"
                r = th[-1:] - p.theta[-1:] if last else th[1:] - p.theta[1:]
            parts.append(r.reshape(-1) * (_DEG * scale))
            paths.append(th)
        r = np.concatenate(parts)
        if not np.all(np.isfinite(r)):
            raise FloatingPointError("diverging prediction")
        return r, paths

    def jacobian(self, x: NDArray[np.float64], paths: list[NDArray | None]) -> NDArray[np.float64]:
        """``dr/dx`` (m, k), exact, for the errors of :meth:`forward` at ``x``."""
        q = self.sc.q(self.weights(x))
        parts = []
        for p, scale, th in zip(self.obj.problems, self.obj.scales, paths):
            inc = np.diff(p.hand_path, axis=0)
            if th is None:  # C2: one step from each measured posture
                R = step_derivatives(p.linkage, p.theta[:-1], inc, q)[1] @ self.groups
            else:
                S = open_loop_sensitivity(p.linkage, th, inc, q, groups=self.groups)
                R = S[-1:] if self.obj.criterion == "C3" else S[1:]
            parts.append(R.reshape(-1, self.k) * (_DEG * scale))
        R = np.concatenate(parts)
        if not np.all(np.isfinite(R)):
            raise FloatingPointError("diverging prediction")
        return R

    def forward_batch(self, X: NDArray[np.float64]) -> tuple[NDArray, list[NDArray | None]]:
        """:meth:`forward` for candidates X (N, k) at once: errors (N, m) and, per problem, the
        trajectories (N, T, 7) (None for C2). Diverging rows get infinite errors."""
        q = self._q_batch(X)
        c = self.obj.criterion
        self.obj.evaluations += len(X)
        parts, paths = [], []
        for p, scale in zip(self.obj.problems, self.obj.scales):
            inc = np.diff(p.hand_path, axis=0)
            th = None
            if c == "C2":
                err = one_step_batch(p.linkage, p.theta[:-1], inc, q) - np.diff(p.theta, axis=0)
            else:
                th = open_loop_batch(p.linkage, p.theta[0], inc, q)
                err = th[:, -1:] - p.theta[-1:] if c == "C3" else th[:, 1:] - p.theta[1:]
            parts.append(err.reshape(len(X), -1) * (_DEG * scale))
            paths.append(th)
        r = np.concatenate(parts, axis=1)
        return np.where(np.isfinite(r), r, np.inf), paths

    def jacobian_batch(self, X: NDArray[np.float64], paths: list[NDArray | None]) -> NDArray:
        """:meth:`jacobian` for candidates X (N, k): (N, m, k)."""
        q = self._q_batch(X)
        n = len(X)
        parts = []
        for p, scale, th in zip(self.obj.problems, self.obj.scales, paths):
            inc = np.diff(p.hand_path, axis=0)
            if th is None:
                m = len(inc)
                _, dfdz = step_derivatives(
                    p.linkage,
                    np.tile(p.theta[:-1], (n, 1)),
                    np.tile(inc, (n, 1)),
                    np.repeat(q, m, axis=0),
                )
                R = (dfdz @ self.groups).reshape(n, m, 7, self.k)
            else:
                S = open_loop_sensitivity_batch(p.linkage, th, inc, q, groups=self.groups)
                R = S[:, -1:] if self.obj.criterion == "C3" else S[:, 1:]
            parts.append(R.reshape(n, -1, self.k) * (_DEG * scale))
        R = np.concatenate(parts, axis=1)
        return np.where(np.isfinite(R), R, 0.0)

    def descend_batch(
        self, X0: NDArray[np.float64], with_prior: bool, iterations: int
    ) -> tuple[NDArray, NDArray]:
        """:meth:`descend` from N starts at once (N, k), a fixed number of iterations: the cheap
        global starts. Returns the end points (N, k) and their penalised values (N,)."""
        X = self._recentre(np.asarray(X0, dtype=float))
        use_prior = with_prior and self.prior_log is not None

        def values(r: NDArray, X: NDArray) -> NDArray:
            v = np.mean(np.abs(r), axis=1)
            if use_prior:
                v = v + np.array([self._prior_term(x) for x in X])
            return np.where(np.isfinite(v), v, np.inf)

        r, paths = self.forward_batch(X)
        V = values(r, X)
        R = self.jacobian_batch(X, paths)
        mu = np.zeros(len(X))
        m = r.shape[1]
        P = self.prior_strength * (np.eye(self.k) - 1.0 / self.k)
        for it in range(iterations):
            live = np.isfinite(V)
            if not live.any():
                break
            a = np.abs(np.where(np.isfinite(r), r, 0.0))
            # Starting nearly least-squares (a wide floor) widens the basins these steps find.
            floor = a.mean(axis=1) * max(EPS_END, BATCH_EPS_START * EPS_SHRINK**it)
            floor = np.maximum(floor, 1e-9)
            w = 1.0 / (m * np.maximum(a, floor[:, None]))
            H = np.einsum("nmk,nm,nml->nkl", R, w, R)
            g = np.einsum("nmk,nm,nm->nk", R, w, np.where(np.isfinite(r), r, 0.0))
            if use_prior:
                H = H + 2.0 * P.T @ P
                g = g + 2.0 * (self.prior_strength * self._prior_gap(X)) @ P
            diag = np.einsum("nkk->nk", H)
            scale = diag + 1e-12 * (diag.mean(axis=1, keepdims=True) + 1e-30)
            A = H + mu[:, None, None] * (scale[:, :, None] * np.eye(self.k))
            steps = self._bounded_steps(X, A, g, live)
            Xn = self._recentre(X + steps)
            rn, pn = self.forward_batch(Xn)
            Vn = values(rn, Xn)
            better = Vn < V
            mu = np.where(better, np.where(mu > 1e-6, mu / 4.0, 0.0), np.maximum(8.0 * mu, 1e-3))
            if better.any():
                X[better], V[better], r[better] = Xn[better], Vn[better], rn[better]
                if it + 1 < iterations:
                    sub = [None if th is None else th[better] for th in pn]
                    R[better] = self.jacobian_batch(Xn[better], sub)
        return X, V

    def _bounded_steps(self, X: NDArray, A: NDArray, g: NDArray, live: NDArray) -> NDArray:
        """:meth:`_bounded_step` for the rows ``live`` of X (N, k), A (N, k, k), g (N, k), all
        at once (zero steps for the other rows): rounds of the same active set, each solving
        the rows that hold the same weights together. Row by row, the same result to the bit
        (the cheap starts often sit on the bound: a loop over them cost a tenth of a fit)."""
        n, k = X.shape
        steps = np.zeros_like(X)
        held = np.zeros((n, k), dtype=bool)
        todo = np.flatnonzero(live)
        for _ in range(k):
            stuck = held[todo].all(axis=1)  # nothing left free: a zero step
            steps[todo[stuck]] = 0.0
            todo = todo[~stuck]
            if len(todo) == 0:
                break
            step = np.zeros((len(todo), k))
            solved = np.ones(len(todo), dtype=bool)
            codes = held[todo] @ (1 << np.arange(k))  # which weights each row holds
            for code in np.unique(codes):
                sel = np.flatnonzero(codes == code)
                free = np.flatnonzero(~held[todo[sel[0]]])
                rows = todo[sel]
                a, b = A[rows][:, free][:, :, free], -g[rows][:, free]
                try:
                    step[np.ix_(sel, free)] = np.linalg.solve(a, b[:, :, None])[:, :, 0]
                except np.linalg.LinAlgError:  # one of them is singular: each on its own
                    for s, a1, b1 in zip(sel, a, b):
                        try:
                            step[s, free] = np.linalg.solve(a1, b1)
                        except np.linalg.LinAlgError:
                            solved[s] = False
            out = self._pushed_out(X[todo], step) & ~held[todo] & solved[:, None]
            step[~solved] = 0.0
            steps[todo] = step
            more = out.any(axis=1)
            held[todo[more]] |= out[more]
            todo = todo[more]
        return steps

    def _box_edges(self, x: NDArray) -> tuple[NDArray, NDArray]:
        """The free logs (x (k,) or rows (N, k)) on the upper and on the lower bound of their
        box."""
        return x >= self.hi - 1e-9, x <= self.lo + 1e-9

    def _span_used(self, x: NDArray) -> NDArray:
        """Whether the logs (x (k,) or each row of (N, k)) already span the 1:ratio range."""
        return np.ptp(x, axis=-1) >= self.hi[0] - self.lo[0] - 1e-9

    def _pushed_off_box(self, x: NDArray, step: NDArray) -> NDArray:
        """With fixed weights: the free logs (x (k,) or rows (N, k)) on a bound of their box
        that ``step`` would push past it."""
        at_hi, at_lo = self._box_edges(x)
        return (at_hi & (step > 0)) | (at_lo & (step < 0))

    def _pushed_out(self, x: NDArray, step: NDArray) -> NDArray:
        """For rows x and steps (N, k): the weights that sit on the bound the step would push
        them past. With fixed weights, each free log's box (:meth:`_pushed_off_box`);
        otherwise, where the step takes the logs' range beyond the 1:ratio span and the
        weights already span it, the largest ones moved up and the smallest moved down
        relative to the others' mean move."""
        if self.fixed_logs:
            return self._pushed_off_box(x, step)
        over = (np.ptp(x + step, axis=1) > self.hi[0] - self.lo[0]) & self._span_used(x)
        top = x >= x.max(axis=1, keepdims=True) - 1e-9
        bottom = x <= x.min(axis=1, keepdims=True) + 1e-9
        inner = ~(top | bottom)
        count = inner.sum(axis=1, keepdims=True)
        mean = np.where(inner, step, 0.0).sum(axis=1, keepdims=True) / np.maximum(count, 1)
        rel = step - np.where(count > 0, mean, 0.0)
        return over[:, None] & ((top & (rel > 0)) | (bottom & (rel < 0)))

    def _on_bound(self, x: NDArray[np.float64]) -> bool:
        """Whether some weight of ``x`` (k,) sits where :meth:`_pushed_out` could hold it: on a
        bound of its box (with fixed weights) or, without, the logs spanning the 1:ratio range."""
        if self.fixed_logs:
            at_hi, at_lo = self._box_edges(x)
            return bool(np.any(at_hi | at_lo))
        return bool(self._span_used(x))

    def _bounded_step(self, x: NDArray[np.float64], A: NDArray, g: NDArray) -> NDArray:
        """The step ``A step = -g``, with the weights that sit on the 1:ratio bound and would be
        pushed past it held where they are (a projected Newton step, :meth:`_pushed_out`):
        clipping such a step afterwards would distort the others' and stall the descent short
        of the optimum."""
        if not self._on_bound(x):  # nothing to hold (the common case): one solve
            try:
                return np.linalg.solve(A, -g)
            except np.linalg.LinAlgError:
                return np.zeros(self.k)
        held = np.zeros(self.k, dtype=bool)
        step = np.zeros(self.k)
        for _ in range(self.k):
            free = ~held
            if not free.any():
                return np.zeros(self.k)
            step = np.zeros(self.k)
            try:
                step[free] = np.linalg.solve(A[np.ix_(free, free)], -g[free])
            except np.linalg.LinAlgError:
                return np.zeros(self.k)
            out = self._pushed_out(x[None], step[None])[0] & free
            if not out.any():
                return step
            held |= out
        return step

    def _recentre(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """Only ratios matter: without fixed weights, centre the logs' range in the box. ``x``
        (k,) or rows (N, k)."""
        if not self.fixed_logs:
            mid = (x.max(axis=-1, keepdims=True) + x.min(axis=-1, keepdims=True)) / 2
            x = x - mid + (self.lo[0] + self.hi[0]) / 2
        return np.clip(x, self.lo, self.hi)

    def descend(
        self,
        x0: NDArray[np.float64],
        with_prior: bool,
        iterations: int,
        tol: float = 1e-6,
        abandon: float = math.inf,
    ) -> tuple[NDArray[np.float64], float, bool]:
        """Minimise the penalised mean |r| by iteratively reweighted least squares (each
        step minimises the quadratic majoriser ``sum r^2 / (2 m |r_0|)``) with Levenberg-
        Marquardt damping and the exact Jacobian. A start still above ``abandon`` after
        :data:`ABANDON_AFTER` iterations is given up (it is in a worse basin). Returns x,
        value, converged."""
        x = self._recentre(np.asarray(x0, dtype=float))
        try:
            r, th = self.forward(x)
            R = self.jacobian(x, th)
        except FloatingPointError:
            return x, math.inf, False
        m = len(r)
        use_prior = with_prior and self.prior_log is not None
        v = float(np.mean(np.abs(r))) + (self._prior_term(x) if use_prior else 0.0)
        mu = 0.0  # plain reweighted steps until one fails
        for it in range(iterations):
            a = np.abs(r)
            # The floor under |r| starts wide and narrows: reweighting with a tight floor from
            # the start pins residuals that cross zero early and can stall short of the optimum.
            floor = max(1e-9, float(a.mean()) * max(EPS_END, EPS_START * EPS_SHRINK**it))
            w = 1.0 / (m * np.maximum(a, floor))
            H = (R.T * w) @ R
            g = (R.T * w) @ r
            if use_prior:
                P = self.prior_strength * (np.eye(self.k) - 1.0 / self.k)
                H = H + 2.0 * P.T @ P
                g = g + 2.0 * P.T @ (self.prior_strength * self._prior_gap(x))
            scale = np.diag(H) + 1e-12 * (np.trace(H) / self.k + 1e-30)
            while True:
                step = self._bounded_step(x, H + mu * np.diag(scale), g)
                xn = self._recentre(x + step)
                try:
                    rn, thn = self.forward(xn)
                    vn = float(np.mean(np.abs(rn))) + (self._prior_term(xn) if use_prior else 0.0)
                except FloatingPointError:
                    vn = math.inf
                if vn < v:
                    break
                mu = max(8.0 * mu, 1e-3)
                if mu > 1e8:
                    return x, v, True
            gain = v - vn
            x, v, r = xn, vn, rn
            if it + 1 >= ABANDON_AFTER and v > abandon:
                return x, v, False
            mu = mu / 4.0 if mu > 1e-6 else 0.0
            if gain <= tol * max(v, 1e-12):
                return x, v, True
            try:
                R = self.jacobian(x, thn)
            except FloatingPointError:
                return x, v, False
        return x, v, False

    def solve(
        self, x_init: NDArray[np.float64], with_prior: bool, tol: float = 1e-6, budget: int = 40
    ) -> tuple[NDArray[np.float64], float]:
        ls = least_squares(
            self.residuals,
            x_init,
            bounds=(self.lo, self.hi),
            args=(with_prior,),
            xtol=tol,
            ftol=tol,
            max_nfev=budget * (self.k + 1),
        )
        return ls.x, self.penalised(ls.x, with_prior)

    def polish(self, x: NDArray[np.float64], with_prior: bool) -> tuple[NDArray[np.float64], float]:
        """Nelder-Mead on the criterion itself, moving only the ratios (k - 1 directions)."""
        v0 = self.penalised(x, with_prior)
        k = self.k
        if not self.polish_on or k < 2 or v0 < 1e-9:
            return x, v0
        basis = np.eye(k)[1:] - np.eye(k)[0]  # directions that change the ratios

        def f(z: NDArray[np.float64]) -> float:
            return self.penalised(x + z @ basis, with_prior)

        z0 = np.zeros(k - 1)
        simplex = np.vstack([z0, 0.05 * np.eye(k - 1)])
        nm = minimize(
            f,
            z0,
            method="Nelder-Mead",
            options={
                "xatol": 1e-4,
                "fatol": 1e-7,
                "maxfev": 25 * (k - 1),
                "initial_simplex": simplex,
            },
        )
        if nm.fun < v0:
            xn = np.clip(x + nm.x @ basis, self.lo, self.hi)
            return xn, self.penalised(xn, with_prior)
        return x, v0


@dataclass(frozen=True)
class _Diagnosis:
    identifiable: bool
    unidentified: tuple[str, ...]
    on_bound: tuple[str, ...]
    spread_percent: NDArray[np.float64]
    starts: tuple[dict, ...]
    notes: tuple[str, ...]
    sharpness: float = math.nan


def _segment_shares(fo: _FastObjective, x: NDArray) -> NDArray:
    """Segment shares (%) of the solution ``x``."""
    w7 = fo.sc.weights7(fo.weights(x))
    return segment_percent(w7 / np.min(w7[np.isfinite(w7)]))


def _share_spread(shares: Sequence[NDArray]) -> NDArray:
    """Per segment, the range (percentage points) of ``shares`` (NaN for a held segment)."""
    return np.array(
        [
            np.nanmax(c) - np.nanmin(c) if np.any(np.isfinite(c)) else np.nan
            for c in np.array(shares).T
        ]
    )


def _moved(fo: _FastObjective, x: NDArray, step: float) -> NDArray:
    """``x`` with each free log-weight moved by ``step`` up (the first k rows) and down (the
    next k), within the box."""
    return np.clip(x + np.vstack([np.eye(fo.k), -np.eye(fo.k)]) * step, fo.lo, fo.hi)


def _doubling_changes(fo: _FastObjective, x: NDArray, value: float, evaluate) -> NDArray:
    """Per free weight, how much doubling or halving it (within the box) raises the criterion
    from ``value``, whichever raises it more; ``evaluate`` maps candidates (M, k) to values."""
    moved = _moved(fo, x, math.log(2.0))
    return (np.asarray(evaluate(moved)) - value).reshape(2, fo.k).max(axis=0)


#: The chaos check at the optimum: each free weight moved by SHARP_STEP (a change of its log:
#: about 2%) either way. On the smooth real segments that raises C1 by 0-6%; on synthetic
#: fits by a median 0.8%, and by up to 136% on near-exact ones (0.03-0.16 deg: C1 is a mean of
#: absolute errors, steep at its minimum), which SHARP_FLOOR_DEG keeps from counting; at the
#: tennis serves' and a box lift's needles, whose open-loop predictions are unstable, by
#: 52-524%: the criterion is a field of needles there, the lowest one a lottery and its
#: weights meaningless for other reaches. Above SHARP (relative) and SHARP_FLOOR_DEG the result says
#: so (C1 and C3: C2 has no recursion to be unstable).
SHARP_STEP, SHARP, SHARP_FLOOR_DEG = 0.02, 0.25, 0.5


def _sharpness(fo: _FastObjective, x: NDArray, value: float, evaluate) -> float:
    """How much moving one free weight by SHARP_STEP either way raises the criterion from
    ``value`` at ``x``, relative to it; ``evaluate`` maps candidates (M, k) to values."""
    return (float(np.max(evaluate(_moved(fo, x, SHARP_STEP)))) - value) / max(value, 1e-12)


def sharpness(problem: ReachProblem, weights: ArrayLike, criterion: str = "C1") -> float:
    """The chaos check :func:`fit_fast` makes at its optimum, at per-angle ``weights`` (7) of
    the paper's four segments (a fit's result, or a reference's): the relative rise of the
    criterion when one segment's weight moves by about 2% (:data:`SHARP_STEP`), the ratios held
    where the fit holds them within the 1:RATIO_RANGE box. With :func:`chaotic` it tells a
    needle."""
    sc = Scenario.four()
    obj = _Objective(problem, sc, criterion)
    lo, hi, fixed = _log_bounds(sc, RATIO_RANGE)
    fo = _FastObjective(obj, sc, lo, hi, fixed, None, 0.0, True)
    w = np.asarray(weights, dtype=float)
    logs = np.log([w[SEGMENT_OF_ANGLE.index(g)] for g in range(len(sc.names))])
    x = fo._recentre(logs - logs.min())
    return _sharpness(
        fo, x, obj.value(fo.weights(x)), lambda X: [obj.value(fo.weights(v)) for v in X]
    )


def chaotic(sharpness: float, value: float) -> bool:
    """A needle: moving one weight by about 2% raises the criterion from ``value`` by more than
    SHARP (relative, ``sharpness``) and SHARP_FLOOR_DEG (deg). False for NaN (not measured)."""
    return bool(sharpness > SHARP and sharpness * max(value, 1e-12) > SHARP_FLOOR_DEG)


def _diagnose(
    fo: _FastObjective,
    results: list[tuple[float, NDArray]],
    best_x: NDArray,
    value: float,
    criterion: str,
    ratio_range: float,
    equal_tolerance: float,
) -> _Diagnosis:
    """What the result says about itself, in the notes users read: other starts that fit as
    well with other shares, weights that barely change the criterion (doubling or halving one
    moves it by less than :data:`SENSITIVITY_DEG` or 1%), weights on the 1:``ratio_range``
    bound."""
    sc = fo.sc
    free = list(sc.free_groups)
    best_v = results[0][0]
    start_rows, near = [], []
    for v, x in results:
        share = _segment_shares(fo, x)
        start_rows.append({"value": float(v), "segment_percent": share.tolist()})
        if v <= best_v * (1 + equal_tolerance) + 1e-9:
            near.append(share)
    spread = _share_spread(near)
    identifiable = bool(np.nanmax(spread) <= 5.0)
    notes = []
    threshold = max(SENSITIVITY_DEG, 0.01 * value)

    def value_of(X: NDArray) -> NDArray:  # one by one: for so few, cheaper than stacked
        return np.array([fo.obj.value(fo.weights(x)) for x in X])

    change = _doubling_changes(fo, best_x, value, value_of)  # identified?
    sharpness = _sharpness(fo, best_x, value, value_of)  # chaotic?
    unidentified = [sc.names[g] for g, c in zip(free, change) if c < threshold]
    if unidentified:
        identifiable = False
        notes.append(
            f"doubling or halving the weight of {', '.join(unidentified)} changes {criterion} by "
            f"less than {threshold:.3g} deg: not identified by this trial"
        )
    if not identifiable:
        notes.append(
            f"{len(near)} starts fit within {equal_tolerance:.0%} of the best criterion with segment "
            f"shares differing by up to {np.nanmax(spread):.1f} points: the weights are not "
            "identified by this trial"
        )
    on_bound = []
    hi = math.log(ratio_range)
    all_logs = np.concatenate([best_x, fo.fixed_logs])
    if len(all_logs) > 1 and np.ptp(all_logs) >= hi * 0.999:  # the weights span the whole range
        for g, xv in zip(free, best_x):
            if xv <= fo.lo[0] + 1e-3 * hi or xv >= fo.hi[0] - 1e-3 * hi:
                on_bound.append(sc.names[g])
        notes.append(
            f"the weights span the whole 1:{ratio_range:g} range ({', '.join(on_bound)} on a bound): "
            "those weights are not identified, only that they are extreme"
        )
    return _Diagnosis(
        identifiable,
        tuple(unidentified),
        tuple(on_bound),
        spread,
        tuple(start_rows),
        tuple(notes),
        sharpness,
    )


#: How the note of a chaotic criterion begins (:func:`_chaos_note`).
CHAOS_NOTE = "the criterion is chaotic here"


def chaos_rise(sharpness: float, criterion: str) -> str:
    """What moving one weight by 2% does: ``"raises C1 by 94%"``, or, where a neighbour's
    prediction diverges (``sharpness`` inf), ``"makes the prediction diverge"``."""
    if math.isfinite(sharpness):
        return f"raises {criterion} by {sharpness:.0%}"
    return "makes the prediction diverge"


def _chaos_note(sharpness: float, criterion: str, jump_deg: float, measured_deg: float) -> str:
    """The note of a chaotic criterion: the rise, and the largest one-frame turn of a joint
    predicted when it is more than twice the largest measured."""
    rise = chaos_rise(sharpness, criterion)
    turns = (f" (it turns a joint by up to {jump_deg:.0f} deg in one frame, the measured "
             f"movement by up to {measured_deg:.0f})" if jump_deg > 2 * measured_deg else "")  # fmt: skip
    return (
        f"{CHAOS_NOTE}: moving one weight by 2% {rise}. The predicted movement "
        f"is unstable{turns}, so this optimum is one narrow needle among many; another may "
        "exist, and these weights will not predict other reaches: fit a shorter segment (the "
        "reach alone), or compare several seeds"
    )


def _largest_turns(problems: Sequence[ReachProblem], q: tuple[float, ...]) -> tuple[float, float]:
    """The largest one-frame change of an angle (deg) in the open-loop prediction with ``q``
    and in the measured angles, over ``problems``."""

    def largest(paths: Iterable[NDArray]) -> float:
        return max(float(np.max(np.abs(np.diff(th, axis=0)), initial=0.0)) for th in paths) * _DEG

    return (largest(np.array(p.open_loop_q(q)) for p in problems),
            largest(p.theta for p in problems))  # fmt: skip


#: Candidates the fast fitter screens (all at once) before its local solves.
SCREEN_CANDIDATES = 128
#: (iterations, relative tolerance) of the first local solve and of the others, which only
#: need to show whether another basin is better.
LOCAL_BUDGET = ((30, 2e-4), (10, 2e-3))
#: A start still this many times the best value after ABANDON_AFTER iterations is given up.
ABANDON, ABANDON_AFTER = 1.5, 3
#: A start that ended apart from the best and within this fraction of it makes the criterion
#: rugged (see fit_fast).
RUGGED = 0.25
#: More of the cheap starts' ends solved on a rugged criterion, before the population search.
RUGGED_STARTS = 5
#: A best optimum that only one of several starts reached makes the criterion rugged (see
#: :meth:`_MultiStart.lone`) only if another start ended within this factor of it. An
#: empirical threshold on the values where the other starts' loose solves stopped: on the
#: corpus (bench/fit_corpus.py, seed 0, and the real segments with seeds 0-7), where the
#: population search then found a lower optimum, the nearest other start had stopped at
#: most 1.86 times as high (synthetic) and 1.61 times (real); on the bench's smooth trials
#: they stop 2-12 times as high, and the search found nothing lower.
LONE_APART = 3.0
#: The population search on a rugged criterion: members, generations.
DE_POPULATION, DE_GENERATIONS = 64, 40
#: Distinct members of the last generation the local solve continues from.
DE_SEEDS = 3
#: At most this many rounds of the population search (another only after one that improved).
DE_ROUNDS = 3
#: A loosely solved start this close (relative) to the best is solved fully before comparing.
CONTENDER = 0.1
#: The cheap global starts: how many (the best distinct screened candidates, equal weights
#: first) and how many reweighted iterations each takes, all at once.
BATCH_STARTS, BATCH_ITERATIONS = 24, 6
BATCH_EPS_START = 50.0
#: With more than one start, one more local solve: from the best cheap end that lies apart
#: from all those chosen (by this factor in some weight ratio, another basin by
#: :func:`_apart`'s measure). Mostly it is the near start, within the factor of 2 that keeps
#: the chosen apart: two ends that close can lie on either side of a ridge (elsewhere it is
#: the next distinct end, a start like the others). On the corpus (bench/fit_corpus.py), problem
#: 80's best basin is reached from an end 1.28-1.5 times the best end's ratios. With seeds 0-2
#: it took the synthetic fits more than 1% above their best known from 3 of 1500 to 0 (NumPy
#: 1.26; 2.3.4: 2 to 1), for 8-9% of a fit's time at 25 frames and 14-18% at 150. Lying next to a
#: chosen start by design, the near start does not count as another start that found the best
#: (see :meth:`_MultiStart.agreeing`): counted so, it hid a lone best (NumPy 2.3.4, problem 80).
NEAR_APART = 1.25
#: Local solves that end within this fraction of the best count as having found it.
AGREEMENT = 0.01


def _screen_candidates(fo: _FastObjective, n: int, gen: np.random.Generator) -> NDArray:
    """Equal weights, then ``n`` points of a scrambled Sobol sequence over the box of
    log-weights (balanced when ``n`` is a power of 2), then the box's corners: optima with a
    joint all but held (a weight on the 1:ratio bound) are common on real data, and the
    corners are where a sequence over the box rarely goes. With more than 5 free weights only
    the corners with one weight high or low."""
    mid = (fo.lo + fo.hi) / 2
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # n not a power of 2: still well spread
        sobol = qmc.Sobol(d=fo.k, scramble=True, seed=gen).random(n)
    k = fo.k
    if k <= 5:
        bits = (np.arange(2**k)[:, None] >> np.arange(k)) & 1
    else:
        bits = np.vstack([np.eye(k, dtype=int), 1 - np.eye(k, dtype=int)])
    bits = bits[(bits.min(axis=1) == 0) & (bits.max(axis=1) == 1)]  # all-low = all-high = mid
    corners = fo.lo + bits * (fo.hi - fo.lo)
    return np.vstack([mid, fo.lo + sobol * (fo.hi - fo.lo), corners])


def _distinct_seeds(
    X: NDArray, V: NDArray, count: int, taken: Sequence[NDArray] = (), factor: float = 2.0
) -> list:
    """The best candidates at least ``factor`` apart in some weight ratio, best first (and
    that far from each of ``taken``). Greedy in the order of V: each pick blocks the candidates
    within that factor of it (Chebyshev distance of the centred logs, all pairs at once)."""
    X, V = np.asarray(X, dtype=float), np.asarray(V, dtype=float)
    order = np.argsort(V, kind="stable")
    finite = np.isfinite(V[order])
    if not finite.all():  # the candidates up to the first non-finite value
        order = order[: int(np.argmin(finite))]
    C = X[order] - X[order].mean(axis=1, keepdims=True)

    def within(c: NDArray) -> NDArray:  # NaN counts as near
        return ~(np.max(np.abs(C - c), axis=1) > math.log(factor))

    blocked = np.zeros(len(order), dtype=bool)
    for t in taken:
        blocked |= within(np.asarray(t, dtype=float) - np.mean(t))
    chosen: list[NDArray] = []
    for i in range(len(order)):
        if len(chosen) >= count:
            break
        if not blocked[i]:
            chosen.append(X[order[i]])
            blocked |= within(C[i])
    return chosen


def _population_search(
    fo: _FastObjective, known: Sequence[NDArray], gen: np.random.Generator
) -> list[NDArray]:
    """Differential evolution over the box of log-weights, each generation evaluated at once
    (:meth:`_FastObjective.screen`), the first generation the ``known`` points (best first)
    topped up by a Sobol sequence. Returns the best :data:`DE_SEEDS` distinct members of the
    last generation, best first."""
    k = fo.k
    init = [np.clip(x, fo.lo, fo.hi) for x in known[: DE_POPULATION // 2]]
    fill = _screen_candidates(fo, DE_POPULATION - len(init), gen)[1:]
    pop = np.vstack([*init, fill])[:DE_POPULATION]
    if k == 1:  # one free weight: the population is the search
        v = fo.screen(pop)
        return [pop[int(np.argmin(v))]]
    res = differential_evolution(
        lambda X: fo.screen(X.T),
        list(zip(fo.lo, fo.hi)),
        init=pop,
        maxiter=DE_GENERATIONS,
        vectorized=True,
        updating="deferred",
        polish=False,
        tol=0.0,
        seed=gen,
    )
    order = np.argsort(res.population_energies, kind="stable")
    best = _distinct_seeds(res.population[order], res.population_energies[order], DE_SEEDS)
    return best or [np.asarray(res.x, dtype=float)]


#: A cheap start's end that fits the full problem more than MISLED times worse than the
#: sampled copy it was found on shows the copy's basins are not the problem's: the criterion
#: is then treated as rugged. On real tennis segments such ends fit 1.9-2.2 times worse; on
#: the synthetic bench's 150-frame reaches at most 1.23 times (most fit better: the copy's
#: longer steps cost the prediction some accuracy).
MISLED = 1.5
#: Problems longer than COARSE_ABOVE frames are screened and take their cheap starts on a
#: copy sampled every ceil((T - 1) / COARSE_FRAMES) frames (22-31 of them for 51-200 frames):
#: these cost per frame, and their ends only seed the local solves, which run on every frame.
#: The criteria C1 and C3 only (C2's one-step errors are per frame already).
COARSE_ABOVE, COARSE_FRAMES = 50, 30


def _coarse_problems(problems: Sequence[ReachProblem], criterion: str) -> list | None:
    """The problems longer than :data:`COARSE_ABOVE` frames sampled every ``ceil((T - 1) /
    COARSE_FRAMES)`` frames (first and last kept; the others of a pooled fit whole), or None
    when none is that long or for C2."""
    if criterion == "C2" or max(len(p.theta) for p in problems) <= COARSE_ABOVE:
        return None
    out = []
    for p in problems:
        long = len(p.theta) > COARSE_ABOVE
        step = max(1, math.ceil((len(p.theta) - 1) / COARSE_FRAMES)) if long else 1
        idx = np.unique(np.r_[np.arange(0, len(p.theta), step), len(p.theta) - 1])
        out.append(ReachProblem(p.linkage, p.theta[idx], p.hand_path[idx], p.name, p.limits))
    return out


def _apart(x: NDArray, y: NDArray, factor: float = 1.25) -> bool:
    """Two solutions differ by more than 25% (``factor``) in some weight ratio (another
    basin)."""
    return float(np.max(np.abs((x - x.mean()) - (y - y.mean())))) >= math.log(factor)


class _MultiStart:
    """The starts of :func:`fit_fast` and what they say together: which found the best, whether
    another basin competes (the criterion is rugged), and the population search then."""

    def __init__(self, fo: _FastObjective, callback: Callback | None) -> None:
        self.fo, self.callback = fo, callback
        self.results: list[tuple[float, NDArray[np.float64]]] = []
        self.stopped = self.improved = False
        self.rivals = 0
        self.global_evals = 0
        self.forced = False  # search='global': the population search ran without a reason
        self.local_best = math.inf
        #: the results of the near start (NEAR_APART): it lies next to a chosen one by design,
        #: so ending beside it is no sign that the two found the same best basin
        self.near: set[int] = set()

    def best(self) -> tuple[float, NDArray[np.float64]]:
        return min(self.results, key=lambda r: r[0])

    def local(self, seeds: Sequence[NDArray]) -> bool:
        """A local solve from each seed; True if the callback asked to stop."""
        fo = self.fo
        for x_init in seeds:
            first = not self.results
            x0 = np.asarray(x_init, dtype=float)
            if fo.exact:
                best = self.best()[0] if self.results else math.inf
                x, v, _ = fo.descend(x0, True, *LOCAL_BUDGET[not first], abandon=ABANDON * best)
            else:
                # The first start is solved tightly; the others only need to show whether a
                # different optimum exists, so a loose solve is enough.
                x, v = fo.solve(x0, True, *((1e-6, 40) if first else (1e-3, 10)))
            self.results.append((v, x))
            if self.callback is not None:
                best_v, best_x = self.best()
                if self.callback(len(self.results), fo.weights(best_x), best_v):
                    return True
        return False

    def agreeing(self) -> int:
        """Starts that found the best optimum: as low (within AGREEMENT) or, solved loosely,
        ending next to it. The near start counts only where it is the best."""
        best_v, best_x = self.best()
        return sum((v <= best_v * (1 + AGREEMENT) + 1e-9 or not _apart(x, best_x))
                   and (j not in self.near or x is best_x)
                   for j, (v, x) in enumerate(self.results))  # fmt: skip

    def lone(self) -> bool:
        """Only one of several starts reached the best optimum, and another ended within
        :data:`LONE_APART` times its value. The others' values are those of loose solves
        (10 iterations) or of solves given up (:data:`ABANDON`), not of basins' floors: on
        the bench's smooth trials such starts stop 4-12 times as high, and solved fully they
        reach the best optimum itself. So the factor is empirical (see :data:`LONE_APART`):
        within it, the population search found lower optima on the corpus; beyond it, never.
        Measured on the exact-derivative search; the finite-difference path's result uses the
        same rule. A start that diverged (inf, NaN) is no rival."""
        if len(self.results) < 2 or self.agreeing() >= 2:
            return False
        best_v = self.best()[0]
        return math.isfinite(best_v) and any(
            best_v < v <= LONE_APART * best_v + 1e-9
            for j, (v, _) in enumerate(self.results)
            if j not in self.near
        )

    def rugged(self) -> bool:
        """Another basin competes: a start that ended apart from the best within
        :data:`RUGGED` of its value, or the best is alone (:meth:`lone`)."""
        best_v, best_x = self.best()
        rival = any(_apart(x, best_x) and v <= best_v * (1 + RUGGED) for v, x in self.results)
        return rival or self.lone()

    def flat(self, tolerance: float = 0.02) -> bool:
        """The best basin is flat where a neighbour may hide: another start within
        ``tolerance`` of the best shares the work out differently (segment shares more than 5
        points apart), or doubling or halving a weight barely moves the criterion (the same
        tests as the result's identifiability notes, here before the last search)."""
        fo = self.fo
        best_v, best_x = self.best()
        near = [_segment_shares(fo, x) for v, x in self.results
                if v <= best_v * (1 + tolerance) + 1e-9]  # fmt: skip
        if len(near) > 1 and np.nanmax(_share_spread(near)) > 5.0:
            return True
        change = _doubling_changes(fo, best_x, best_v, fo.screen)
        return bool(np.any(change < max(SENSITIVITY_DEG, 0.01 * best_v)))

    def misled(self, chosen: Sequence[NDArray], coarse: _FastObjective | None) -> bool:
        """The sampled copy the cheap starts ran on misleads: one of their ``chosen`` ends fits
        the full problem more than :data:`MISLED` times (and :data:`SENSITIVITY_DEG`) worse
        than the copy. Its basins are then not the problem's (real recordings): the criterion
        is treated as rugged. Without the prior, which is the same on both."""
        fo = self.fo
        return coarse is not None and any(
            fo.penalised(x, False) > MISLED * coarse.penalised(x, False) + SENSITIVITY_DEG
            for x in chosen
        )

    def settle(self) -> None:
        """Solve fully the loose starts that ended close in value but apart from the best: one
        of them may lie in a better basin."""
        best_v, best_x = self.best()
        for j, (v, x) in enumerate(self.results):
            if _apart(x, best_x) and v <= best_v * (1 + CONTENDER):
                xs, vs, _ = self.fo.descend(x, True, *LOCAL_BUDGET[0])
                self.results[j] = (vs, xs)

    def exact_search(
        self, starts: int, screen: int, search: str, gen, coarse: _FastObjective | None = None
    ) -> None:
        """Screen, local starts, and on a rugged criterion the population search. With
        ``coarse`` (the problems sampled every few frames, :func:`_coarse_problems`) the
        screen and the cheap starts run on it; the local solves and the population search
        always run on every frame (on the coarse copy the population search misses real
        recordings' narrow basins: 7 of the corpus's 494 problems, all real, ended above 1.01
        of the best known, worst 1.515)."""
        fo = self.fo
        glob = coarse or fo
        # Equal weights always start (the screen's values rank candidates, not basins: a poor
        # candidate can lie in the best basin); the screen's best distinct candidates follow.
        X = _screen_candidates(fo, screen, gen)
        V = glob.screen(X)
        seeds = [X[0]] + _distinct_seeds(X[1:], V[1:], BATCH_STARTS - 1, [X[0]])
        # The cheap global starts: a few reweighted steps from each, all at once; the best
        # distinct ends are then solved one by one.
        Xb, Vb = glob.descend_batch(np.array(seeds), True, BATCH_ITERATIONS)
        order = np.argsort(Vb, kind="stable")
        chosen = _distinct_seeds(Xb[order], Vb[order], starts)
        if starts > 1:
            extra = _distinct_seeds(Xb[order], Vb[order], 1, chosen, NEAR_APART)
            # beside a chosen one (within the factor that keeps those apart), or simply the next
            # distinct end, which counts as any start does
            if extra and any(not _apart(extra[0], c, 2.0) for c in chosen):
                self.near = {len(chosen)}
            chosen = chosen + extra
        self.stopped = self.local(chosen)
        if self.stopped:
            return
        self.settle()
        self.forced = search == "global"
        if self.forced or (
            search == "auto" and (self.rugged() or self.flat() or self.misled(chosen, coarse))
        ):
            # A rugged criterion: more of the cheap starts' ends are solved first (the basins
            # are many and narrow), then the population search.
            taken = [x for _, x in self.results]
            more = _distinct_seeds(Xb[order], Vb[order], RUGGED_STARTS, taken)
            self.stopped = self.local(more)
            if self.stopped:
                return
            self.settle()
            self.local_best = self.best()[0]
            # Rounds of the population search, each seeded with the best found so far, while
            # a round still improves on the last by more than AGREEMENT (real recordings).
            for _ in range(DE_ROUNDS):
                before = self.best()[0]
                ranked = sorted(self.results, key=lambda r: r[0])
                known = [x for _, x in ranked] + list(X[np.argsort(V)])
                seeds = _population_search(fo, known, gen)
                self.global_evals += DE_POPULATION * (DE_GENERATIONS + 1 if fo.k > 1 else 1)
                self.stopped = self.local(seeds)
                if self.stopped:
                    break
                self.settle()
                if self.best()[0] >= before * (1 - AGREEMENT):
                    break
            self.improved = self.best()[0] < self.local_best * (1 - AGREEMENT) - 1e-9

    def finish(self) -> tuple[NDArray[np.float64], float, bool]:
        """The best solution solved fully (or polished), and whether it may be local."""
        order = sorted(range(len(self.results)), key=lambda j: self.results[j][0])
        self.results = [self.results[j] for j in order]
        self.near = {i for i, j in enumerate(order) if j in self.near}
        if self.fo.exact:
            best_x, best_v, _ = self.fo.descend(self.results[0][1], True, *LOCAL_BUDGET[0])
        else:
            best_x, best_v = self.fo.polish(self.results[0][1], True)
        self.results[0] = (best_v, best_x)
        # A rugged criterion: the optimum found may not be the global one when the population
        # search improved on every local start, when other basins fit nearly as well (within
        # CONTENDER, but not as well: within AGREEMENT is a flat valley, the weights not
        # identified, which the notes say), or when only one of several starts reached it
        # and another ended within LONE_APART of it (lone).
        low, high = best_v * (1 + AGREEMENT) + 1e-9, best_v * (1 + CONTENDER)
        self.rivals = sum(_apart(x, best_x) and low < v <= high for v, x in self.results[1:])
        lone = self.global_evals == 0 and self.lone()
        return best_x, best_v, self.improved or self.rivals > 0 or lone

    def searched_note(self, best_v: float) -> str | None:
        """What a population search that found nothing lower says (the other notes say what
        one that did, or rivals, mean): why it ran, and the other basins the starts ended in.
        This note raises no flag: on the corpus's 612 seeded fits 215 say it (195 of the 500
        synthetic ones), and 2 of them (a tennis serve with two seeds) ended 46% above the
        best known optimum, the others within 1% of it. Nothing when a callback stopped the
        search."""
        if self.global_evals == 0 or self.improved or self.rivals or self.stopped:
            return None
        best_x = self.results[0][1]
        others = sorted(v for v, x in self.results[1:]
                        if math.isfinite(v) and v > best_v * (1 + AGREEMENT) + 1e-9 and _apart(x, best_x))  # fmt: skip
        basins = ""
        if others:
            if best_v > 1e-6:
                low, high = (f"{v / best_v - 1:.0%}" for v in (others[0], others[-1]))
                span = (low if low == high else f"{low}-{high}") + " above it"
            else:  # a criterion of about 0 (an exact fit): a share of it says nothing
                low, high = (f"{v:.2g}" for v in (others[0], others[-1]))
                span = f"at {low if low == high else f'{low}-{high}'} deg"
            basins = (f"; {len(others)} of the {len(self.results) - 1} other starts ended in other "
                      f"basins {span}")  # fmt: skip
        why = "as asked" if self.forced else "the criterion looked rugged"
        return (
            f"{why}, a global search ({self.global_evals} evaluations) found no optimum lower "
            f"than this one{basins}: a lower one is not ruled out (compare fits with other seeds)"
        )

    def notes(self, best_v: float, possibly_local: bool) -> list[str]:
        if self.improved:
            return [
                f"the criterion is rugged: a global search ({self.global_evals} evaluations) "
                f"found an optimum {1 - best_v / max(self.local_best, 1e-12):.0%} below every "
                "local start's; another may exist (compare with the annealing, --method anneal)"
            ]
        if self.rivals:
            searched = (f", and a global search ({self.global_evals} evaluations) found none "
                        "lower") if self.global_evals else ""  # fmt: skip
            return [
                f"the criterion is rugged: {self.rivals} other start(s) ended in other basins "
                f"{AGREEMENT:.0%}-{CONTENDER:.0%} above this optimum{searched}; another may exist "
                "(compare with the annealing, --method anneal)"
            ]
        if possibly_local:
            # the near start beside another (NEAR_APART) is not one of the starts compared
            others = sorted(v for j, (v, _) in enumerate(self.results) if j and j not in self.near)
            return [
                f"only 1 of {len(others) + 1} starts reached this optimum (the others ended "
                f"{others[0] / max(best_v, 1e-12) - 1:.0%} or more higher): a better one may "
                "exist; fit with search='global' (or more starts) to check"
            ]
        return []


def fit_fast(
    problem: Problems,
    criterion: str = "C1",
    scenario: Scenario | str | int = "4",
    *,
    starts: int = 3,
    screen: int = SCREEN_CANDIDATES,
    rng: int | np.random.Generator | None = 0,
    ratio_range: float = RATIO_RANGE,
    prior: ArrayLike | None = None,
    prior_strength: float = 0.0,
    polish: bool = True,
    equal_tolerance: float = 0.02,
    callback: Callback | None = None,
    derivatives: str = "exact",
    search: str = "auto",
) -> FitResult:
    """Fit the log-weights: a global screen, then local solves from the best distinct
    candidates, each with the exact derivatives of the recursion.

    1. ``screen`` candidates (equal weights, a seeded scrambled Sobol sequence over the box of
       log-weights, and the box's corners) are evaluated at once
       (``core.sensitivity.open_loop_batch``).
    2. The cheap global starts: :data:`BATCH_STARTS` of them (equal weights and the best
       distinct candidates) take :data:`BATCH_ITERATIONS` reweighted least-squares steps at
       once, nearly least squares at first (wider basins); the ``starts`` best distinct ends
       (a factor of 2 apart in some weight ratio) and, with more than one start, the best end
       apart from those by :data:`NEAR_APART` are then solved one by one: the criterion
       itself (a mean of absolute errors) minimised by iteratively reweighted least squares
       with Levenberg-Marquardt damping, its Jacobian the exact forward sensitivities of the
       recursion, steps projected onto the 1:ratio bound.
    3. The check (``search='auto'``): when another basin competes (a start that ended apart
       from the best within :data:`RUGGED` of its value, or only one start that reached it
       while another ended within :data:`LONE_APART` times its value),
       when the best basin is flat (:meth:`_MultiStart.flat`), or when a cheap start's end
       fits the full problem more than :data:`MISLED` times worse than the sampled copy it
       was found on (below), the criterion is rugged, as on real recordings whose model error
       leaves narrow valleys: a population search (differential evolution,
       :data:`DE_POPULATION` members for :data:`DE_GENERATIONS` generations, each generation
       evaluated at once, seeded with the local solutions and the screen's best) runs, and the
       local solve continues from its best. The result says its optimum may not be global
       (``possibly_local``, and a note first in the list) when the population search improved
       on every local start, when other starts ended in other basins :data:`AGREEMENT` to
       :data:`CONTENDER` above it, or when only one of several starts reached it (as above).
       A population search that found nothing lower is not a flag: the last note says so
       (:meth:`_MultiStart.searched_note`).
       ``search='local'`` never runs the population search, ``'global'`` always does.
    4. The chaos check: each free weight moved by about 2% either way (:data:`SHARP_STEP`). An
       optimum that this raises by more than :data:`SHARP` (and :data:`SHARP_FLOOR_DEG`) is a
       needle in a field of them, where the predicted movement is unstable: the result says
       so (``sharpness``, ``possibly_local``, a note), since no number of starts makes the
       lowest needle certain and its weights predict nothing else.

    On problems longer than :data:`COARSE_ABOVE` frames the screen and the cheap starts run on
    a copy sampled every few frames (22-31 of them; C1 and C3): they only seed the local
    solves, which run on every frame, as does the population search. ``evaluations`` counts
    those on the sampled copy too (each costs about a fifth of one on every frame).

    Within a range of motion (``problem.limits``) the steps are an active set without a
    closed-form derivative, and with ``derivatives='finite'`` (the method before the exact
    derivatives, kept for comparison): no screen; ``starts`` starts (equal weights, then
    seeded uniform ones), each a bounded least-squares solve on finite differences, the best
    polished by Nelder-Mead on the criterion (``polish``).

    Every weight stays within ``ratio_range`` of every other. A solution with a weight on that
    bound is flagged in ``on_bound``: such a weight is not identified by the trial. Solutions of
    the other starts within ``equal_tolerance`` (relative) of the best criterion are compared:
    if their segment shares differ by more than 5 percentage points the result is marked not
    ``identifiable`` and ``spread_percent`` gives the range per segment.

    ``prior`` (group weights, e.g. a preset or another fit) with ``prior_strength`` > 0 pulls
    the log-weight ratios towards it (a penalty ``sum (prior_strength * (log w - log
    prior))^2`` in degrees, on the centred logs); the note then states the criterion this
    costs against the unregularised fit. Each weight is also doubled and halved at the
    solution: one that changes the criterion by less than :data:`SENSITIVITY_DEG` (or 1%) is
    listed in ``unidentified``. ``callback(start_index, best_group_weights, best_value)`` may
    stop early.
    """
    t_start = time.perf_counter()
    sc = Scenario.parse(scenario)
    obj = _Objective(problem, sc, criterion)
    gen, seed = _rng(rng)
    if starts < 1:
        raise FitError(f"starts must be at least 1, got {starts}")
    if screen < 1:
        raise FitError(f"screen must be at least 1 candidate, got {screen}")
    if derivatives not in ("exact", "finite"):
        raise FitError(f"derivatives={derivatives!r}: use 'exact' or 'finite'")
    lo_b, hi_b, fixed_logs = _log_bounds(sc, ratio_range)
    fo = _FastObjective(
        obj,
        sc,
        lo_b,
        hi_b,
        fixed_logs,
        _prior_log(sc, prior, prior_strength),
        prior_strength,
        polish,
    )
    fo.exact = _exact(obj.problems, derivatives)
    if search not in ("auto", "local", "global"):
        raise FitError(f"search={search!r}: use 'auto', 'local' or 'global'")
    ms = _MultiStart(fo, callback)
    coarse = None  # the sampled copy the exact search screens on, if any
    if fo.exact:
        coarse = fo.sampled()
        ms.exact_search(starts, screen, search, gen, coarse)
    else:
        mid = (lo_b + hi_b) / 2
        ms.stopped = ms.local([mid] + [gen.uniform(lo_b, hi_b) for _ in range(starts - 1)])
    best_x, best_v, possibly_local = ms.finish()
    results = ms.results
    value = obj.value(fo.weights(best_x))
    diag = _diagnose(fo, results, best_x, value, criterion, ratio_range, equal_tolerance)
    notes = ms.notes(best_v, possibly_local)
    if criterion != "C2" and chaotic(diag.sharpness, value):
        possibly_local = True
        turns = _largest_turns(obj.problems, sc.q(fo.weights(best_x)))
        notes.append(_chaos_note(diag.sharpness, criterion, *turns))
    notes += list(diag.notes)
    if fo.prior_log is not None:
        if fo.exact:
            x_free, _, _ = fo.descend(best_x, False, 60)
        else:
            x_free, _ = fo.polish(fo.solve(best_x, False)[0], False)
        free_value = obj.value(fo.weights(x_free))
        notes.append(
            f"the prior costs {value - free_value:+.3f} deg of {criterion} "
            f"({value:.3f} with it, {free_value:.3f} without)"
        )
    searched = ms.searched_note(best_v)
    if searched is not None:
        notes.append(searched)
    return _finish(
        problem,
        sc,
        criterion,
        fo.weights(best_x),
        value,
        "fast",
        seed,
        len(results),
        obj.evaluations + (coarse.obj.evaluations if coarse is not None else 0),
        "callback" if ms.stopped else "converged",
        t_start,
        starts=diag.starts,
        spread_percent=diag.spread_percent,
        identifiable=diag.identifiable,
        on_bound=diag.on_bound,
        unidentified=diag.unidentified,
        notes=tuple(notes),
        possibly_local=possibly_local,
        sharpness=diag.sharpness,
    )


def fit_weights(
    problem: Problems,
    criterion: str = "C1",
    scenario: Scenario | str | int = "4",
    method: str = "fast",
    **options,
) -> FitResult:
    """Fit with ``method='fast'`` (default, :func:`fit_fast`) or ``'anneal'`` (the paper's).

    ``starts``, ``screen``, ``search`` and ``derivatives`` belong to the fast fitter; the
    annealing, one seeded run, ignores them."""
    if method == "fast":
        return fit_fast(problem, criterion, scenario, **options)
    if method == "anneal":
        for fast_only in ("starts", "screen", "search", "derivatives"):
            options.pop(fast_only, None)
        return anneal(problem, criterion, scenario, **options)
    raise FitError(f"method {method!r} is not 'fast' or 'anneal'")


def fit_pooled(
    problems: Sequence[ReachProblem],
    criterion: str = "C1",
    scenario: Scenario | str | int = "4",
    method: str = "fast",
    **options,
) -> FitResult:
    """One weight set fitted jointly on many trials: the criterion is the mean of the trials'
    criteria (each trial counts once, whatever its length). Options as :func:`fit_weights`;
    ``FitResult.criteria`` are the means too. (Every fitter also takes a list of problems;
    this name says what it does.)"""
    if isinstance(problems, ReachProblem):
        raise FitError("fit_pooled takes a list of trials; use fit_weights for one")
    return fit_weights(_as_problems(problems), criterion, scenario, method, **options)


@dataclass(frozen=True)
class CrossExamination:
    """Fits with each criterion, each scored with all three (the paper's cross-examination).

    ``table[i][j]`` is criterion j of the solution fitted with criterion i; ``chosen`` the
    criterion whose solution is kept, ``result`` that fit.
    """

    fits: dict[str, FitResult]
    table: NDArray[np.float64]
    chosen: str
    result: FitResult
    #: A progress callback stopped it: the last fit may be cut short.
    stopped: bool = False

    def rows(self) -> list[list[str]]:
        head = ["fitted with", *CRITERIA, "segment % (torso, clavicle, upper arm, forearm)"]
        out = [head]
        for i, c in enumerate(self.fits):  # the fits made, not every criterion there is
            mark = " *" if c == self.chosen else ""
            shares = ", ".join(f"{v:.1f}" for v in self.fits[c].segment_percent)
            out.append([c + mark] + [f"{v:.3f}" for v in self.table[i]] + [shares])
        return out


def cross_examine(
    problem: ReachProblem,
    scenario: Scenario | str | int = "4",
    method: str = "fast",
    criteria: Sequence[str] = CRITERIA,
    *,
    progress: Progress | None = None,
    **options,
) -> CrossExamination:
    """Fit with each criterion, score every solution with all three, keep the best overall.

    The paper determined the final set "from three solutions based on their respective three
    criterion values". We make that rule explicit: each solution's score is the sum over the
    three criteria of its value divided by the best value any solution reached on that
    criterion; the lowest score wins, ties going to C1 (MODEL.md: C1 is the one to trust).

    ``progress(fraction, best_value) -> bool`` is told how far the whole examination is (0..1)
    and returns True to stop: the fits made so far are examined (a fit cut short keeps its best
    weights)."""
    if "callback" in options:
        raise FitError("cross_examine reports through progress=, not callback=")
    fits: dict[str, FitResult] = {}
    stop = False
    total = max(
        1,
        int(options.get("max_iterations", ANNEAL_ITERATIONS))
        if method == "anneal"
        else _local_solves(
            problem, int(options.get("starts", 3)), options.get("derivatives", "exact")
        ),
    )
    for k, c in enumerate(criteria):

        def on_step(i: int, best_w: ArrayLike, best_v: float, k: int = k) -> bool:
            nonlocal stop
            if progress is not None and progress((k + min(i / total, 1.0)) / len(criteria), best_v):
                stop = True
            return stop

        fits[c] = fit_weights(problem, c, scenario, method, callback=on_step, **options)
        if stop:
            break
    xe = choose_cross_examined(fits)
    return replace(xe, stopped=stop)


def fit_trial(
    problem: ReachProblem,
    criterion: str = "ALL",
    scenario: Scenario | str | int = "4",
    method: str = "fast",
    *,
    progress: Progress | None = None,
    **options,
) -> tuple[FitResult, NDArray[np.float64] | None]:
    """One fit (``criterion`` C1, C2 or C3) or the paper's cross-examination (``'ALL'``), with
    ``progress`` as in :func:`cross_examine`. Returns the result and, for a complete
    cross-examination, its 3x3 table (rows: fitted with, columns: scored with C1-C3)."""
    if criterion != "ALL":
        return cross_examine(
            problem, scenario, method, (criterion,), progress=progress, **options
        ).result, None
    xe = cross_examine(problem, scenario, method, CRITERIA, progress=progress, **options)
    if xe.stopped:  # stopped part-way (even in the last fit): the best fit made so far
        return min(xe.fits.values(), key=lambda r: r.criteria["C1"]), None
    return xe.result, xe.table


def choose_cross_examined(fits: Mapping[str, FitResult]) -> CrossExamination:
    """The cross-examination of fits already made (criterion name -> fit); see
    :func:`cross_examine` for the rule."""
    fits = dict(fits)
    table = np.array([[fits[c].criteria[k] for k in CRITERIA] for c in fits])
    best = np.maximum(table.min(axis=0), 1e-12)
    score = (table / best).sum(axis=1)
    names = list(fits)
    order = sorted(range(len(names)), key=lambda i: (round(score[i], 9), names[i] != "C1"))
    chosen = names[order[0]]
    return CrossExamination(fits, table, chosen, fits[chosen])
