"""Strategies that depend on the reach: a movement type picked from the target, and a fitted
model of the weights as a function of where the target is.

Weights fitted to one reach predict other reaches poorly (issue 12: median C1 15.9 deg over
110 ordered pairs of real movements, against 17.2 deg for equal weights). Zhang & Chaffin
(2000) predicted novel reaches far better by making the weights a function of the reach. Two
ways here:

* :func:`auto_strategy`: the paper's movement types, AP / ML / UD, picked from the hand's
  dominant direction of travel, each with its preset (``core.strategies``);
* :class:`StrategyModel`: the centred log-weights of the four segments as regularised linear
  functions of features of the reach (:data:`FEATURES`): the direction of the target from the
  shoulder, its distance over the arm's length, its height over the shoulder's, and the
  movement type. Fitted in two stages from a batch of trials: each trial's own fit, then a
  ridge regression of its log-weights on its features (the intercept unpenalised, so a strong
  ``ridge`` gives every reach the trials' mean strategy). Saved as JSON next to the
  strategies.

All positions are in the model's base frame (MODEL.md section 1: x the subject's right, y
anterior, z up, origin L5/S1), metres.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .criteria import ReachProblem
from .errors import ErgoReachError
from .fit import RATIO_RANGE
from .kinematics import forward_kinematics, wrist_position
from .linkage import Linkage
from .strategies import STRATEGY_PRESETS, Strategy

FORMAT = "ergoreach-strategy-model"
#: The least spread of a standardised feature a model file may give (1e-320 overflowed the
#: weights to NaN): a feature that varies less across the trials is fitted as constant.
MIN_SCALE = 1e-9
VERSION = 1
MOVEMENT_TYPES = ("AP", "ML", "UD")
#: The features of a reach, in the order of a model's coefficients.
FEATURES = (
    "direction x (right)",
    "direction y (forward)",
    "direction z (up)",
    "distance / arm length",
    "height / shoulder height",
    "AP",
    "ML",
    "UD",
)


def movement_of(displacement: ArrayLike) -> str:
    """The paper's movement type of a hand displacement (3,): ``'ML'`` if it is mostly along x,
    ``'AP'`` along y, ``'UD'`` along z."""
    d = np.abs(np.asarray(displacement, dtype=float).ravel())
    if d.shape != (3,) or not np.all(np.isfinite(d)) or not d.any():
        raise ErgoReachError(
            f"a reach needs a finite, non-zero hand displacement, got {d.tolist()}"
        )
    return ("ML", "AP", "UD")[int(np.argmax(d))]


def auto_strategy(start: ArrayLike, target: ArrayLike) -> Strategy:
    """The AP, ML or UD preset for a reach from hand position ``start`` to ``target`` (3,) m;
    AP for a target where the hand already is (as :func:`reach_features` reads it)."""
    move = np.asarray(target, dtype=float) - np.asarray(start, dtype=float)
    kind = movement_of(move) if np.all(np.isfinite(move)) and np.linalg.norm(move) > 1e-9 else "AP"
    return STRATEGY_PRESETS[kind]


def reach_features(linkage: Linkage, theta0: ArrayLike, target: ArrayLike) -> NDArray[np.float64]:
    """The :data:`FEATURES` (8,) of a reach from posture ``theta0`` (7,) rad to ``target``
    (3,) m: unit direction from the acromion, distance from it over the arm (upper arm +
    forearm), target height over acromion height (both above L5/S1), one-hot movement type."""
    th = np.asarray(theta0, dtype=float)
    tgt = np.asarray(target, dtype=float)
    if (
        th.shape != (7,)
        or tgt.shape != (3,)
        or not (np.all(np.isfinite(th)) and np.all(np.isfinite(tgt)))
    ):
        raise ErgoReachError(
            "reach features need a start posture (7 angles) and a target (x, y, z)"
        )
    joints = forward_kinematics(linkage, th)
    shoulder = joints[2]
    offset = tgt - shoulder
    dist = float(np.linalg.norm(offset))
    direction = offset / dist if dist > 1e-9 else np.zeros(3)
    kind = movement_of(tgt - joints[4]) if np.linalg.norm(tgt - joints[4]) > 1e-9 else "AP"
    onehot = [1.0 if kind == m else 0.0 for m in MOVEMENT_TYPES]
    arm = linkage.l3 + linkage.l4
    height = tgt[2] / shoulder[2] if abs(shoulder[2]) > 1e-9 else 0.0
    return np.array([*direction, dist / arm, height, *onehot])


def path_target(linkage: Linkage, theta0: ArrayLike, path: ArrayLike) -> tuple[NDArray, NDArray]:
    """The hand at ``theta0`` and where a hand ``path`` (T, 3) ends once shifted to start
    there, as the prediction shifts it (m, model frame)."""
    hand0 = wrist_position(linkage, np.asarray(theta0, dtype=float))
    p = np.asarray(path, dtype=float)
    return hand0, p[-1] - p[0] + hand0


def problem_features(problem: ReachProblem) -> NDArray[np.float64]:
    """:func:`reach_features` of a measured reach: its first posture and the end of its hand
    path (:func:`path_target`)."""
    _, target = path_target(problem.linkage, problem.theta[0], problem.hand_path)
    return reach_features(problem.linkage, problem.theta[0], target)


def _centred_logs(weights: ArrayLike) -> NDArray[np.float64]:
    w = np.asarray(weights, dtype=float).ravel()
    if w.shape == (7,):
        w = w[[0, 2, 3, 5]]  # the four-segment scenario's weights, one per segment
    if w.shape != (4,) or not np.all(np.isfinite(w)) or not np.all(w > 0):
        raise ErgoReachError(
            f"a strategy model needs 4 finite positive segment weights, got {w.tolist()}"
        )
    z = np.log(w)
    return z - z.mean()


#: Rounds of :meth:`StrategyModel.strategy_at_grip` (features from the wrist's end of a
#: prediction with the last round's weights), and the frames of the path each predicts.
GRIP_ROUNDS, GRIP_PATH_FRAMES = 2, 26


@dataclass(frozen=True)
class StrategyModel:
    """Centred log segment weights ``z = intercept + coef @ ((features - mean) / scale)``.

    ``intercept`` (4,), ``coef`` (4, 8), ``mean`` and ``scale`` (8,) standardise the features;
    ``ridge`` the penalty it was fitted with; ``trials`` how many trials it learned from.
    """

    intercept: NDArray[np.float64]
    coef: NDArray[np.float64]
    mean: NDArray[np.float64]
    scale: NDArray[np.float64]
    ridge: float
    trials: int
    name: str = "model"

    @classmethod
    def fit(
        cls, features: ArrayLike, weights: ArrayLike, ridge: float = 1.0, name: str = "model"
    ) -> StrategyModel:
        """Ridge regression of each trial's centred log-weights (``weights`` (n, 4) or (n, 7),
        e.g. its own fit) on its ``features`` (n, 8). ``ridge`` >= 0 (on standardised
        features); with fewer than 2 trials only the intercept is fitted."""
        F = np.atleast_2d(np.asarray(features, dtype=float))
        Z = np.array([_centred_logs(w) for w in np.atleast_2d(np.asarray(weights, dtype=float))])
        if len(F) != len(Z) or F.shape[1:] != (len(FEATURES),) or len(F) == 0:
            raise ErgoReachError(
                f"a strategy model needs one feature row ({len(FEATURES)} values) per trial's "
                f"weights, got {F.shape} features and {len(Z)} weight sets"
            )
        if not (ridge >= 0 and math.isfinite(ridge)):
            raise ErgoReachError(f"ridge must be a finite number >= 0, got {ridge}")
        mean = F.mean(axis=0)
        scale = F.std(axis=0)
        scale = np.where(scale >= MIN_SCALE, scale, 1.0)
        X = (F - mean) / scale
        intercept = Z.mean(axis=0)
        if len(F) < 2:
            coef = np.zeros((4, len(FEATURES)))
        else:
            A = X.T @ X + max(ridge, 1e-9) * np.eye(X.shape[1])
            coef = np.linalg.solve(A, X.T @ (Z - intercept)).T
        return cls(intercept, coef, mean, scale, float(ridge), len(F), name)

    def log_weights(self, features: ArrayLike) -> NDArray[np.float64]:
        f = np.asarray(features, dtype=float)
        return self.intercept + self.coef @ ((f - self.mean) / self.scale)

    def weights(self, features: ArrayLike) -> NDArray[np.float64]:
        """Four segment weights for a reach's features, the smallest 1 and none above the
        fitter's ratio range (a reach unlike the training ones must not get absurd weights)."""
        with np.errstate(all="ignore"):
            z = self.log_weights(features)
        if not np.all(np.isfinite(z)):
            raise ErgoReachError(
                f"the strategy model {self.name!r} gives no finite weights for this reach (its "
                "coefficients or scales are out of range): fit it again (validate --model-out)"
            )
        return np.exp(np.minimum(z - z.min(), math.log(RATIO_RANGE)))

    def strategy(self, linkage: Linkage, theta0: ArrayLike, target: ArrayLike) -> Strategy:
        """The model's strategy for a reach from ``theta0`` to ``target`` (see
        :func:`reach_features`)."""
        from .predict import expand_weights

        w = self.weights(reach_features(linkage, theta0, target))
        return Strategy(self.name, expand_weights(w), f"strategy model ({self.trials} trials)")

    def strategy_at_grip(
        self, body: Linkage, chain: Linkage, theta0: ArrayLike, target: ArrayLike
    ) -> Strategy:
        """The model's strategy for a reach whose grip point goes to ``target``: ``chain`` is
        ``body``'s linkage extended to the grip point (:func:`~core.linkage.grip_linkage`). The
        model learned from wrist paths (:func:`problem_features`), so the features are read in
        the wrist's terms: ``body``'s wrist at ``theta0`` and where the wrist ends when the grip
        point arrives. That end depends on the weights: a first guess moves the target by the
        hand's offset at the start, then the wrist's end of a prediction with the guess's
        weights (closed loop, the straight path) gives the features, :data:`GRIP_ROUNDS`
        times. A prediction refused (out of reach) keeps the weights found so far."""
        from .paths import minimum_jerk_path
        from .predict import predict

        th0, tgt = np.asarray(theta0, dtype=float), np.asarray(target, dtype=float)
        grip0 = wrist_position(chain, th0)
        s = self.strategy(body, th0, tgt - (grip0 - wrist_position(body, th0)))
        path = minimum_jerk_path(grip0, tgt, 1.0, GRIP_PATH_FRAMES - 1)
        for _ in range(GRIP_ROUNDS):
            try:
                end = predict(chain, th0, path, s.weights, closed_loop=True).theta[-1]
            except ErgoReachError:
                break
            s = self.strategy(body, th0, wrist_position(body, end))
        return s

    def as_dict(self) -> dict:
        return {
            "format": FORMAT,
            "version": VERSION,
            "name": self.name,
            "features": list(FEATURES),
            "segments": ["torso", "clavicle", "upper arm", "forearm"],
            "intercept": self.intercept.tolist(),
            "coef": self.coef.tolist(),
            "mean": self.mean.tolist(),
            "scale": self.scale.tolist(),
            "ridge": self.ridge,
            "trials": self.trials,
        }

    def save(self, path: str | Path) -> None:
        text = json.dumps(self.as_dict(), indent=1, allow_nan=False)  # standard JSON
        Path(path).write_text(text + "\n", encoding="utf-8")

    @classmethod
    def from_dict(cls, d: dict, where: str = "the strategy model") -> StrategyModel:
        if not isinstance(d, dict) or d.get("format") != FORMAT:
            raise ErgoReachError(f"{where} is not an ErgoReach strategy model (format {FORMAT!r})")
        version = d.get("version")
        if type(version) is not int or version != VERSION:  # not True, which == 1
            raise ErgoReachError(
                f"{where}: version {d.get('version')!r}, but this ErgoReach reads version "
                f"{VERSION}; fit the model again (validate --model-out)"
            )
        features = d.get("features")
        if not isinstance(features, list) or features != list(FEATURES):
            raise ErgoReachError(
                f"{where}: its features {d.get('features')} are not the {len(FEATURES)} this "
                f"ErgoReach computes ({', '.join(FEATURES)}); fit the model again (validate "
                "--model-out)"
            )
        try:
            arrays = {
                k: np.asarray(d[k], dtype=float) for k in ("intercept", "coef", "mean", "scale")
            }
            ridge, trials = float(d["ridge"]), int(d["trials"])
        except (KeyError, TypeError, ValueError, OverflowError) as exc:
            raise ErgoReachError(f"{where}: a field is missing or not a number ({exc})") from None
        if not (math.isfinite(ridge) and ridge >= 0.0 and trials >= 1):
            raise ErgoReachError(
                f"{where}: ridge must be a finite number >= 0 and trials a whole number >= 1, got "
                f"{ridge!r} and {trials!r}"
            )
        shapes = {
            "intercept": (4,),
            "coef": (4, len(FEATURES)),
            "mean": (len(FEATURES),),
            "scale": (len(FEATURES),),
        }
        for k, shape in shapes.items():
            if arrays[k].shape != shape or not np.all(np.isfinite(arrays[k])):
                raise ErgoReachError(f"{where}: {k} must be {shape} finite numbers")
        if not np.all(arrays["scale"] >= MIN_SCALE):
            raise ErgoReachError(
                f"{where}: scale must be at least {MIN_SCALE:g} (a feature's spread)"
            )
        return cls(
            arrays["intercept"],
            arrays["coef"],
            arrays["mean"],
            arrays["scale"],
            ridge,
            trials,
            str(d.get("name", "model")),
        )

    @classmethod
    def load(cls, path: str | Path) -> StrategyModel:
        p = Path(path)
        try:
            if p.stat().st_size > 2**20:
                raise ErgoReachError(f"{p}: over 1 MB, not a strategy model")
            data = json.loads(p.read_text(encoding="utf-8-sig"))
        except FileNotFoundError:
            raise ErgoReachError(f"{p}: no such strategy model file") from None
        except (OSError, UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
            raise ErgoReachError(f"{p}: not a readable strategy model ({exc})") from None
        return cls.from_dict(data, str(p))


def fit_strategy_model(
    problems: Sequence[ReachProblem],
    own_weights: Sequence[ArrayLike],
    ridge: float = 1.0,
    name: str = "model",
) -> StrategyModel:
    """A :class:`StrategyModel` from trials and their own fitted segment weights."""
    feats = [problem_features(p) for p in problems]
    return StrategyModel.fit(feats, np.asarray(own_weights, dtype=float), ridge, name)


def strategy_for_reach(
    choice: str,
    linkage: Linkage,
    theta0: ArrayLike,
    target: ArrayLike,
    model: StrategyModel | None = None,
    body: Linkage | None = None,
) -> Strategy:
    """The strategy for one reach: ``'AUTO'`` (the movement type's preset, from the move of the
    point that reaches), ``'MODEL'`` (the strategy ``model``'s prediction) or a preset's name
    (``core.strategies.preset``). ``linkage`` ends at the point that reaches; when that is a
    grip point, ``body`` is the linkage to the wrist, in whose terms the model's features are
    read (:meth:`StrategyModel.strategy_at_grip`)."""
    key = choice.upper()
    if key == "AUTO":
        return auto_strategy(wrist_position(linkage, np.asarray(theta0, dtype=float)), target)
    if key == "MODEL":
        if model is None:
            raise ErgoReachError(
                "weights MODEL need a strategy model: give one (reach --strategy-model FILE; "
                "fit it with validate --model-out FILE)"
            )
        if body is None or body == linkage:
            return model.strategy(linkage, theta0, target)
        return model.strategy_at_grip(body, linkage, theta0, target)
    from .strategies import preset

    return preset(choice)
