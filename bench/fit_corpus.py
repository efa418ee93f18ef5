"""A corpus of reach-fitting problems that look like real data, with cached reference optima.

The question it answers: how far above the best C1 we know of does the default fit
(``fit_fast(problem, "C1")``: 3 starts and the near one) land?

* :func:`corpus`: every reach segment of the shared real trials (each at 25 Hz and at the
  file's rate, when that gives 20-200 frames; right and, where the file has it, left side), then
  ``n_synthetic`` seeded synthetic reaches that the model does *not* generate exactly: weights
  that change during the reach, a fitting linkage 2-6% off the generating one, 2-5 mm marker
  noise (angles 0.5-2 deg) low-passed at 6 Hz, a pelvis that drifts a few cm, start postures
  scattered about the seated one. Paths: the paper's 12 protocol paths for statures 1.5-1.95 m
  of both sexes, and minimum-jerk reaches to random reachable targets. 20-200 frames.
* :func:`references`: per problem the best C1 of a 30-start fast fit and two 2000-iteration
  anneals, and for the real segments (rugged, some chaotic: those miss optima others find)
  also of the default fit with seeds 0-7 and a global 20-start fit with six seeds, cached in
  JSON (key: name and a hash of the data) and written as it goes.
* :func:`evaluate`: a fitter's C1 against the references, per kind of problem.

    PYTHONPATH=. .venv/bin/python bench/fit_corpus.py [--n 500] [--limit N] [--refs-only]
    # the default fit with seeds 0, 1 and 2 (a miss rate over seeds; which seeds miss moves
    # with a machine's rounding):
    PYTHONPATH=. .venv/bin/python bench/fit_corpus.py --fit-seeds 0-2
    # the same problems fitted under Blender 5.x's NumPy 2:
    PYTHONPATH=. .venv/bin/python bench/fit_corpus.py --refs-only --save-problems out/corpus.pkl
    PYTHONPATH=. .venv-53/bin/python bench/fit_corpus.py --problems out/corpus.pkl
"""

from __future__ import annotations

import argparse
import functools
import hashlib
import importlib.util
import json
import math
import multiprocessing as mp
import pickle
import re
import statistics
import subprocess
import sys
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, replace
from pathlib import Path
from types import ModuleType

import numpy as np
from numpy.typing import NDArray

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from core.cleaning import lowpass
from core.criteria import ReachProblem
from core.errors import ErgoReachError
from core.fit import chaotic, sharpness
from core.kinematics import forward_kinematics, safe_step, wrist_and_jacobian_scalar
from core.linkage import SEXES, Linkage
from core.paths import PROTOCOL_TRIALS, SEATED_POSTURE, minimum_jerk_path, protocol_paths
from core.predict import geometry, inverse_squared
from core.readers import read_trial
from core.rom import default_rom
from core.synthetic import posture_reaching
from core.trials import TrialOptions, prepare_trial

ROOT = Path(__file__).resolve().parents[1]
DATA = Path("/work/shared/data")
#: The real trials: (short name, file). The two box-lift files hold the same trial (their
#: segments are kept once, see :func:`_same_data`).
REAL_TRIALS = (
    ("boxlift", DATA / "pyomeca-irsst-boxlift" / "markers_analogs.c3d"),
    ("boxlift-csv", DATA / "pyomeca-irsst-boxlift" / "markers.csv"),
    ("tennis", DATA / "kineticstoolkit" / "kinematics_tennis_serve.c3d"),
)
#: Loader variants tried per file and side: the defaults, longer gap filling (the box lift has
#: 12- and 14-frame gaps in the wrist), and cutting to the longest clean stretch.
LOAD_VARIANTS = (("default", {}), ("gap15", {"max_gap": 15}), ("cut", {"cut": True}))
FRAMES = (20, 200)
RATES = (25.0, 50.0, 60.0, 100.0)
STATURES = (1.5, 1.95)
WEIGHT_RANGE = 30.0
CUTOFF_HZ = 6.0
DEFAULT_CACHE = ROOT / "out" / "fit_corpus_refs.json"
#: The references fit with ``core/fit.py`` as of this commit (the last before the fit rewrite),
#: so that they do not move with work in progress; ``None`` would take the working tree's.
REFERENCE_FIT_REV = "6875e84abd4e33040f16800426b76a0265cd3741"
#: The real segments' sweep, with ``core/fit.py`` as of REAL_SWEEP_REV: the default fit over
#: seeds 0 .. REAL_SWEEP_SEEDS - 1, and the fit with ``search='global', starts=20`` over seeds
#: 100 .. 100 + REAL_GLOBAL_SEEDS - 1 (on the tennis serves either finds optima the other and
#: the 30-start fit miss).
REAL_SWEEP_REV = "52a680c1b530f9c68ce70f0fd30f70840fb1fbf8"
REAL_SWEEP_SEEDS, REAL_GLOBAL_SEEDS = 8, 6
MISMATCHES = {
    "w": ("weights vary", "weights change during the reach"),
    "L": ("links off", "fitting linkage 2-6% off per link"),
    "n": ("noise", "marker noise 2-5 mm, angles 0.5-2 deg, low-passed"),
    "d": ("pelvis drift", "pelvis drift of a few cm"),
    "s": ("start scatter", "start posture scattered about the seated one"),
}
#: Random targets come from postures in these ranges (deg), within the default range of motion.
TARGET_RANGES_DEG = ((-40, 10), (-20, 20), (-30, 30), (-20, 120), (-90, 20), (-40, 40), (10, 130))
#: Start postures: the seated one plus uniform offsets up to these (deg), kept within the limits.
START_SPREAD_DEG = (10.0, 8.0, 10.0, 20.0, 15.0, 20.0, 25.0)
_DEG = 180.0 / math.pi


def kind_of(name: str) -> str:
    """``'real/tennis'``, ``'syn/protocol'``... : the first two parts of a problem's name."""
    return "/".join(name.split("/")[:2])


def tags_of(name: str) -> str:
    """The mismatch letters of a synthetic problem (see :data:`MISMATCHES`), else ``''``."""
    return name.rsplit("/", 1)[-1] if name.startswith("syn/") else ""


def data_hash(p: ReachProblem) -> str:
    """A short hash of what the problem fits: angles, hand path and linkage."""
    h = hashlib.sha1()
    h.update(np.ascontiguousarray(p.theta, dtype=np.float64).tobytes())
    h.update(np.ascontiguousarray(p.hand_path, dtype=np.float64).tobytes())
    h.update(repr(p.linkage.as_dict()).encode())
    return h.hexdigest()[:12]


def _check(p: ReachProblem) -> bool:
    """Finite, and the equal-weight prediction does not diverge."""
    return bool(np.all(np.isfinite(p.theta)) and math.isfinite(p.criterion("C1", np.ones(4))))


# -- real trials ------------------------------------------------------------------------------


def _same_data(a: ReachProblem, b: ReachProblem, tol: float = 1e-4) -> bool:
    """The same reach up to file-format rounding (the box lift's C3D and CSV differ by 1e-6)."""
    la, lb = a.linkage.as_dict(), b.linkage.as_dict()
    return (
        a.theta.shape == b.theta.shape
        and float(np.max(np.abs(a.theta - b.theta))) < tol
        and float(np.max(np.abs(a.hand_path - b.hand_path))) < tol
        and all(abs(la[k] - lb[k]) < tol for k in la)
    )


#: Decimals the real segments' angles (rad) and hand paths (m) are rounded to. The same file
#: read in another process can give angles one rounding apart (about 1 run in 5-20, 4e-16
#: rad, with the same joint centres), and on the chaotic tennis serves that moves the fit by
#: a sixth and the data hash the references are cached under: rounded, every process builds
#: the same problems.
ROUND_TO = 9


def real_problems(verbose: bool = True) -> list[ReachProblem]:
    """Every reach segment of :data:`REAL_TRIALS`, at 25 Hz and at the file's rate (kept when
    20-200 frames), both sides; duplicates (same data under another file or loader) dropped;
    the data rounded to :data:`ROUND_TO` decimals."""

    def say(msg: str) -> None:
        if verbose:
            print(f"[corpus] {msg}")

    out: list[ReachProblem] = []
    for short, path in REAL_TRIALS:
        if not path.is_file():
            say(f"skip {path}: no such file")
            continue
        try:
            trial = read_trial(path)
        except ErgoReachError as e:
            say(f"skip {path}: {e}")
            continue
        for side in ("right", "left"):
            loaded = False
            errors = []
            for variant, extra in LOAD_VARIANTS:
                try:
                    base = prepare_trial(trial, TrialOptions(side=side, **extra))
                except ErgoReachError as e:
                    errors.append(f"{variant}: {str(e).splitlines()[0][:120]}")
                    continue
                loaded = True
                rates = [25.0] + ([None] if abs(base.rate - 25.0) > 1e-9 else [])
                for seg in base.segments:
                    for rate in rates:
                        label = "25Hz" if rate else f"{base.rate:g}Hz"
                        name = f"real/{short}/{side}-{variant}/seg{seg.index}/{label}"
                        try:
                            opts = TrialOptions(side=side, segment=seg.index, rate=rate, **extra)
                            r = prepare_trial(trial, opts).reach
                            p = ReachProblem(r.linkage, np.round(r.theta, ROUND_TO),
                                             np.round(r.hand_path, ROUND_TO), name=name)  # fmt: skip
                        except ErgoReachError as e:
                            say(f"skip {name}: {e}")
                            continue
                        if not FRAMES[0] <= p.frames <= FRAMES[1]:
                            say(f"skip {name}: {p.frames} frames, outside {FRAMES[0]}-{FRAMES[1]}")
                            continue
                        if not _check(p):
                            say(f"skip {name}: not finite or the equal-weight prediction diverges")
                            continue
                        twin = next((q.name for q in out if _same_data(p, q)), None)
                        if twin is not None:
                            say(f"skip {name}: same data as {twin}")
                            continue
                        out.append(p)
            if not loaded:
                say(f"skip {path.name} ({side}): " + "; ".join(errors))
    return out


# -- synthetic problems -----------------------------------------------------------------------


@dataclass(frozen=True)
class _Spec:
    """How one synthetic problem is made (everything random already drawn)."""

    source: str  # 'protocol' or 'minjerk'
    code: str
    sex: str
    stature: float
    frames: int
    rate: float
    tags: str


def _log_uniform_weights(gen: np.random.Generator) -> NDArray[np.float64]:
    return np.exp(gen.uniform(0.0, math.log(WEIGHT_RANGE), 4))


def _clip_to_rom(theta: NDArray[np.float64], margin_deg: float = 2.0) -> NDArray[np.float64]:
    rom = default_rom()
    m = math.radians(margin_deg)
    return np.clip(theta, np.array(rom.lower) + m, np.array(rom.upper) - m)


def _start_guess(gen: np.random.Generator, scatter: bool) -> NDArray[np.float64]:
    seated = np.array(SEATED_POSTURE)
    if not scatter:
        return seated
    spread = np.radians(START_SPREAD_DEG)
    return _clip_to_rom(seated + gen.uniform(-spread, spread))


def _generate_angles(
    linkage: Linkage,
    theta0: NDArray[np.float64],
    path: NDArray[np.float64],
    w_start: NDArray[np.float64],
    w_end: NDArray[np.float64],
) -> NDArray[np.float64]:
    """The open-loop recursion (MODEL.md section 4) along ``path`` with segment weights moving
    log-linearly from ``w_start`` to ``w_end`` over the reach (constant when equal)."""
    geom = geometry(linkage)
    inc = np.diff(path, axis=0)
    n = len(inc)
    th = list(map(float, theta0))
    out = [th]
    for t, (dx, dy, dz) in enumerate(inc.tolist()):
        f = t / max(n - 1, 1)
        w = np.exp((1.0 - f) * np.log(w_start) + f * np.log(w_end))
        q = inverse_squared(w)
        jr = wrist_and_jacobian_scalar(th, *geom)
        d = safe_step(jr, q, dx, dy, dz, 0.0)
        th = [a + b for a, b in zip(th, d)]
        out.append(th)
    return np.array(out)


def _draw_spec(i: int, gen: np.random.Generator) -> _Spec:
    source = "protocol" if gen.random() < 0.6 else "minjerk"
    code = PROTOCOL_TRIALS[int(gen.integers(12))] if source == "protocol" else "R"
    sex = SEXES[int(gen.integers(len(SEXES)))]
    stature = float(gen.uniform(*STATURES))
    frames = int(round(math.exp(gen.uniform(math.log(FRAMES[0]), math.log(FRAMES[1])))))
    rate = float(RATES[int(gen.integers(len(RATES)))])
    # A reach of 20-200 frames at this rate must last 0.4-4 s; pick another rate otherwise.
    while not 0.4 <= (frames - 1) / rate <= 4.0:
        rate = float(RATES[int(gen.integers(len(RATES)))])
    tags = ""
    while not tags:  # each mismatch with probability 0.6, at least one
        tags = "".join(k for k in MISMATCHES if gen.random() < 0.6)
    return _Spec(source, code, sex, stature, frames, rate, tags)


def _synthetic_one(i: int, seed: int) -> ReachProblem:
    """Synthetic problem ``i``: seeded by ``(seed, i)`` alone, so a corpus of n problems is
    the first n of a larger one. A draw whose prediction diverges or leaves the range of motion
    is redrawn (same seed stream)."""
    gen = np.random.default_rng(np.random.SeedSequence([seed, i]))
    rom = default_rom()
    lo, hi = np.array(rom.lower) - 0.05, np.array(rom.upper) + 0.05
    for _attempt in range(50):
        sp = _draw_spec(i, gen)
        L = Linkage.from_stature(sp.stature, sp.sex)
        duration = (sp.frames - 1) / sp.rate
        guess = _start_guess(gen, "s" in sp.tags)
        if sp.source == "protocol":
            paths = {p.code: p.path for p in protocol_paths(L, duration, sp.rate)}
            path = paths[sp.code]
            try:
                th0 = posture_reaching(L, path[0], guess, _log_uniform_weights(gen))
            except ErgoReachError:
                continue
        else:
            th0 = guess
            lo_t, hi_t = np.radians(np.array(TARGET_RANGES_DEG, dtype=float)).T
            target_posture = _clip_to_rom(gen.uniform(lo_t, hi_t))
            start, end = forward_kinematics(L, np.stack([th0, target_posture]))[:, 4]
            if np.linalg.norm(end - start) < 0.1:
                continue
            path = minimum_jerk_path(start, end, duration, sp.rate)
        if not (np.all(np.isfinite(th0)) and rom.contains(th0, 0.05)):
            continue
        w0 = _log_uniform_weights(gen)
        w1 = _log_uniform_weights(gen) if "w" in sp.tags else w0
        with np.errstate(all="ignore"):
            theta = _generate_angles(L, th0, path, w0, w1)
        if not np.all(np.isfinite(theta)):
            continue
        if np.max(np.abs(np.diff(theta, axis=0))) > math.radians(8.0):
            continue  # a jump: the arm went through the straight-arm singularity
        if np.any(theta < lo) or np.any(theta > hi):
            continue  # outside the range of motion: not a posture a person takes
        hand = forward_kinematics(L, theta)[:, 4]
        if "d" in sp.tags:  # the pelvis drifts: the hand moves in ways the angles do not explain
            direction = gen.normal(size=3)
            direction[2] *= 0.5
            direction /= np.linalg.norm(direction)
            amount = gen.uniform(0.02, 0.05)
            shape = np.linspace(0.0, 1.0, sp.frames) ** gen.uniform(0.7, 1.5)
            hand = hand + amount * np.outer(shape, direction)
        if "n" in sp.tags:
            sigma_m = gen.uniform(0.002, 0.005)
            sigma_rad = math.radians(gen.uniform(0.5, 2.0))
            hand = lowpass(hand + sigma_m * gen.standard_normal(hand.shape), sp.rate, CUTOFF_HZ)
            theta = lowpass(
                theta + sigma_rad * gen.standard_normal(theta.shape), sp.rate, CUTOFF_HZ
            )
        fit_linkage = L
        if "L" in sp.tags:
            e = gen.uniform(0.02, 0.06, 4) * gen.choice([-1.0, 1.0], 4)
            fit_linkage = replace(
                L, l1=L.l1 * (1 + e[0]), l2=L.l2 * (1 + e[1]), l3=L.l3 * (1 + e[2]),
                l4=L.l4 * (1 + e[3]),
            )  # fmt: skip
        name = (
            f"syn/{sp.source}/{i:04d}/{sp.code}-{sp.sex[0]}{sp.stature:.2f}-"
            f"{sp.frames}f{sp.rate:g}Hz/{sp.tags}"
        )
        p = ReachProblem(fit_linkage, theta, hand, name=name)
        if _check(p):
            return p
    raise RuntimeError(f"synthetic problem {i}: no valid draw in 50 attempts")


def synthetic_problems(n: int, seed: int = 0) -> list[ReachProblem]:
    return [_synthetic_one(i, seed) for i in range(n)]


def corpus(n_synthetic: int = 500, seed: int = 0, verbose: bool = True) -> list[ReachProblem]:
    """The real problems, then ``n_synthetic`` synthetic ones; names unique and stable."""
    problems = real_problems(verbose) + synthetic_problems(n_synthetic, seed)
    names = [p.name for p in problems]
    assert len(set(names)) == len(names), "problem names must be unique"
    return problems


# -- references -------------------------------------------------------------------------------


@functools.cache
def load_fit(rev: str | None = None) -> ModuleType:
    """``core.fit``, or (``rev`` a git revision) ``core/fit.py`` as of that revision, loaded as
    a sibling module of ``core`` so that its relative imports use today's other modules."""
    if rev is None:
        import core.fit

        return core.fit
    source = subprocess.run(
        ["git", "-C", str(ROOT), "show", f"{rev}:core/fit.py"],
        check=True, capture_output=True, text=True,
    ).stdout  # fmt: skip
    name = f"core._fit_at_{rev[:12]}"
    spec = importlib.util.spec_from_loader(name, loader=None)
    assert spec is not None
    module = importlib.util.module_from_spec(spec)
    module.__package__ = "core"
    module.__file__ = f"{ROOT / 'core' / 'fit.py'}@{rev[:12]}"
    sys.modules[name] = module  # dataclasses look their module up while the source runs
    exec(compile(source, module.__file__, "exec"), module.__dict__)
    return module


def _source_id(rev: str | None) -> str:
    if rev is None:
        return (
            "working tree " + hashlib.sha1((ROOT / "core" / "fit.py").read_bytes()).hexdigest()[:12]
        )
    return rev[:12]


def _reference_one(p: ReachProblem, fit_rev: str | None = REFERENCE_FIT_REV) -> dict:
    fit = load_fit(fit_rev)
    anneal, fit_fast = fit.anneal, fit.fit_fast
    runs = {}
    t = time.perf_counter()
    runs["fast30"] = fit_fast(p, "C1", starts=30, rng=1)
    t_fast = time.perf_counter() - t
    t = time.perf_counter()
    runs["anneal0"] = anneal(p, "C1", early_stop=False, rng=0)
    runs["anneal1"] = anneal(p, "C1", early_stop=False, rng=1)
    t_anneal = time.perf_counter() - t
    values = {k: float(p.criterion("C1", r.weights)) for k, r in runs.items()}
    best_key = min(values, key=lambda k: values[k])
    w = np.asarray(runs[best_key].weights, dtype=float)
    return {
        "name": p.name,
        "hash": data_hash(p),
        "best": values[best_key],
        **values,
        "best_of": best_key,
        "weights": [float(v) for v in w / w.min()],
        "frames": p.frames,
        "kind": kind_of(p.name),
        "seconds": {"fast30": t_fast, "anneals": t_anneal},
        "fit_source": _source_id(fit_rev),
    }


def _sweep_one(ref: dict, p: ReachProblem) -> dict:
    """``ref`` with ``sweep``: the best C1 of the default fit (``core/fit.py`` as of
    :data:`REAL_SWEEP_REV`) over seeds 0 .. :data:`REAL_SWEEP_SEEDS` - 1 and of the global
    20-start fit over :data:`REAL_GLOBAL_SEEDS` seeds from 100, and its best taken from there
    when it is lower."""
    fit_fast = load_fit(REAL_SWEEP_REV).fit_fast
    t = time.perf_counter()
    fits = {f"seed{s}": fit_fast(p, "C1", rng=s) for s in range(REAL_SWEEP_SEEDS)}
    for s in range(100, 100 + REAL_GLOBAL_SEEDS):
        fits[f"global{s}"] = fit_fast(p, "C1", rng=s, search="global", starts=20)
    values = {k: float(p.criterion("C1", r.weights)) for k, r in fits.items()}
    j = min(values, key=values.__getitem__)
    out = dict(ref)
    out["sweep"] = {"source": REAL_SWEEP_REV[:12], "seeds": REAL_SWEEP_SEEDS,
                    "global_seeds": REAL_GLOBAL_SEEDS, "best": values[j],
                    "seconds": time.perf_counter() - t}  # fmt: skip
    if values[j] < ref["best"]:
        w = np.asarray(fits[j].weights, dtype=float)
        out.update(best=values[j], best_of=j, weights=[float(v) for v in w / w.min()])
    return out


def _swept(ref: dict) -> bool:
    """Whether ``ref`` has the sweep of :data:`REAL_SWEEP_REV` over :data:`REAL_SWEEP_SEEDS` and
    :data:`REAL_GLOBAL_SEEDS`."""
    sweep = ref.get("sweep") or {}
    return (sweep.get("source"), sweep.get("seeds"), sweep.get("global_seeds")) == (
        REAL_SWEEP_REV[:12],
        REAL_SWEEP_SEEDS,
        REAL_GLOBAL_SEEDS,
    )


def _load_cache(cache: Path) -> dict[str, dict]:
    if cache.is_file():
        try:
            return json.loads(cache.read_text())
        except json.JSONDecodeError:
            print(f"[refs] {cache} is not valid JSON: starting afresh")
    return {}


def _save_cache(cache: Path, data: dict[str, dict]) -> None:
    cache.parent.mkdir(parents=True, exist_ok=True)
    tmp = cache.with_suffix(".tmp")
    tmp.write_text(json.dumps(data, indent=1, sort_keys=True))
    tmp.replace(cache)


def references(
    problems: Iterable[ReachProblem],
    cache: Path = DEFAULT_CACHE,
    workers: int = 1,
    save_every: int = 10,
    fit_rev: str | None = REFERENCE_FIT_REV,
) -> dict[str, dict]:
    """``{name: reference}`` for each problem (see :func:`_reference_one`; the fits from
    ``core/fit.py`` at git revision ``fit_rev``), computed only for problems not in ``cache``
    under the same name and data hash; the cache is rewritten every ``save_every`` new results
    and at the end. The real segments' sweep (:func:`_sweep_one`, always with
    :data:`REAL_SWEEP_REV`, in this process) is added where the cache lacks it, saved after
    each."""
    cache = Path(cache)
    problems = list(problems)
    data = _load_cache(cache)
    key = {p.name: f"{p.name}@{data_hash(p)}" for p in problems}
    todo = [p for p in problems if key[p.name] not in data]
    if todo:
        print(
            f"[refs] {len(problems) - len(todo)} cached, {len(todo)} to compute ({workers} worker)"
        )
        t0 = time.perf_counter()
        done = 0
        ctx = mp.get_context("spawn")
        with ctx.Pool(workers) as pool:
            job = functools.partial(_reference_one, fit_rev=fit_rev)
            for ref in pool.imap_unordered(job, todo, chunksize=1):
                data[f"{ref['name']}@{ref['hash']}"] = ref
                done += 1
                if done % save_every == 0 or done == len(todo):
                    _save_cache(cache, data)
                    el = time.perf_counter() - t0
                    print(
                        f"[refs] {done}/{len(todo)} in {el:.0f} s "
                        f"(eta {el / done * (len(todo) - done):.0f} s)",
                        flush=True,
                    )
    swept = [p for p in problems
             if kind_of(p.name).startswith("real") and not _swept(data[key[p.name]])]  # fmt: skip
    if swept:
        print(f"[refs] the default fit over seeds 0-{REAL_SWEEP_SEEDS - 1} and the global one "
              f"over {REAL_GLOBAL_SEEDS} seeds on {len(swept)} real segments, in this process")  # fmt: skip
        for done, p in enumerate(swept, start=1):
            data[key[p.name]] = _sweep_one(data[key[p.name]], p)
            _save_cache(cache, data)
            print(f"[refs] swept {done}/{len(swept)}", flush=True)
    return {p.name: data[key[p.name]] for p in problems}


# -- evaluation -------------------------------------------------------------------------------


_REFERENCE_SHARPNESS: dict[str, float] = {}


def reference_sharpness(p: ReachProblem, ref: dict) -> float:
    """How much moving one weight of the reference optimum by about 2% raises its C1
    (relative): the chaos check that :func:`core.fit.fit_fast` makes at its own optimum, at the
    reference's. A reference that is a needle (:func:`core.fit.chaotic`) is the lowest of a
    field of them, which another seed's fit need not find and whose weights predict nothing
    else. NaN without the reference's weights."""
    if "weights" not in ref:
        return math.nan
    if p.name not in _REFERENCE_SHARPNESS:
        _REFERENCE_SHARPNESS[p.name] = sharpness(p, ref["weights"])
    return _REFERENCE_SHARPNESS[p.name]


def evaluate(
    fitter: Callable[[ReachProblem], object],
    problems: Iterable[ReachProblem],
    refs: dict,
    seed: int | None = None,
) -> list[dict]:
    """One row per problem: the fitter's C1 (recomputed from its weights), the reference best,
    their ratio, whether the result is flagged ``possibly_local`` or (unflagged) its last note
    says a lower optimum is not ruled out (``noted``), whether the reference optimum is a
    needle (``ref_needle``, :func:`reference_sharpness`), and the time the fit took; ``seed``
    is only recorded."""
    rows = []
    for p in problems:
        t = time.perf_counter()
        error, flagged, noted, sharpness = "", False, False, math.nan
        try:
            res = fitter(p)
            value = float(p.criterion("C1", res.weights))  # type: ignore[attr-defined]
            flagged = bool(getattr(res, "possibly_local", False))
            notes = getattr(res, "notes", ())
            noted = not flagged and bool(notes) and "not ruled out" in notes[-1]
            sharpness = float(getattr(res, "sharpness", math.nan))
        except Exception as e:  # a fitter that fails on a problem scores inf, and says why
            value, error = math.inf, f"{type(e).__name__}: {e}"
        ms = (time.perf_counter() - t) * 1e3
        best = float(refs[p.name]["best"])
        ref_needle = chaotic(reference_sharpness(p, refs[p.name]), best)
        rows.append({
            "name": p.name, "kind": kind_of(p.name), "tags": tags_of(p.name),
            "frames": p.frames, "value": value, "best": best,
            "ratio": value / best if best > 0 else (1.0 if value <= 0 else math.inf),
            "ms": ms, "best_of": refs[p.name].get("best_of", ""), "error": error,
            "flagged": flagged, "noted": noted, "sharpness": sharpness, "seed": seed,
            "ref_needle": ref_needle,
        })  # fmt: skip
    return rows


def _summary_line(label: str, rows: list[dict]) -> str:
    r = [x["ratio"] for x in rows]
    silent = [x for x in rows if x["ratio"] > 1.01 and not x["flagged"]]
    noted = sum(x.get("noted", False) for x in silent)
    return (
        f"{label:<26} {len(rows):>5} {statistics.median(r):>8.4f} {max(r):>8.3f} "
        f"{sum(v > 1.01 for v in r):>6} {len(silent):>7} {noted:>6} "
        f"{sum(_needle(x) for x in rows):>7} "
        f"{sum(x['ratio'] > 1.01 and x.get('ref_needle', False) for x in rows):>9} "
        f"{statistics.median(x['ms'] for x in rows):>9.0f}"
    )


def _needle(row: dict) -> bool:
    """The fit's optimum is a needle of a chaotic criterion (:func:`core.fit.chaotic`)."""
    return chaotic(row["sharpness"], row["value"])


def table(rows: list[dict], worst: int = 10) -> str:
    """Per kind (and per synthetic mismatch letter): count, median and worst ratio value/best,
    count above 1.01, of them not flagged ``possibly_local`` (silent) and of those the ones
    whose last note says a lower optimum is not ruled out (noted), fits whose optimum is a
    needle (chaotic), misses whose reference optimum is a needle (vs needle: the lowest of a
    field of needles, a lottery), median ms per fit; then the ``worst`` problems. Rows of several seeds
    (``--fit-seeds``) count once per seed, and a line per seed follows each kind."""
    head = (f"{'kind':<26} {'count':>5} {'median':>8} {'worst':>8} {'>1.01':>6} {'silent':>7} "
            f"{'noted':>6} {'chaotic':>7} {'vs needle':>9} {'ms/fit':>9}")  # fmt: skip
    lines = [head, "-" * len(head)]
    seeds = sorted({x["seed"] for x in rows if x.get("seed") is not None})
    for kind in sorted({x["kind"] for x in rows}):
        lines.append(_summary_line(kind, [x for x in rows if x["kind"] == kind]))
        if len(seeds) > 1:
            for seed in seeds:
                sub = [x for x in rows if x["kind"] == kind and x.get("seed") == seed]
                lines.append(_summary_line(f"  seed {seed}", sub))
    for tag, (short, _) in MISMATCHES.items():
        sub = [x for x in rows if tag in x["tags"]]
        if sub:
            lines.append(_summary_line(f"  syn, {tag}: {short}", sub))
    lines.append(_summary_line("all", rows))
    lines += ["", "mismatches: " + "; ".join(f"{k} {v[1]}" for k, v in MISMATCHES.items())]
    lines += ["", f"{worst} worst (ratio value/best):"]
    lines.append(f"{'name':<60} {'seed':>4} {'frames':>6} {'value':>8} {'best':>8} {'ratio':>7} "
                 f"{'best by':>9} {'flagged':>7} {'2% rise':>7} {'ref needle':>10}")  # fmt: skip
    for x in sorted(rows, key=lambda x: -x["ratio"])[:worst]:
        flag = "yes" if x["flagged"] else "noted" if x.get("noted") else "no"
        lines.append(
            f"{x['name']:<60} {x.get('seed', ''):>4} {x['frames']:>6} {x['value']:>8.4f} "
            f"{x['best']:>8.4f} {x['ratio']:>7.3f} {x['best_of']:>9} {flag:>7} "
            f"{x['sharpness']:>7.0%} {'yes' if x.get('ref_needle') else 'no':>10}"
        )
    failed = [x for x in rows if x["error"]]
    if failed:
        lines += ["", f"{len(failed)} fit(s) failed:"]
        lines += [f"  {x['name']}: {x['error']}" for x in failed]
    return "\n".join(lines)


def _seed_list(text: str) -> list[int]:
    """``0-2`` or ``0,3,5`` (or a mix): the seeds, in order, each once."""
    seeds: list[int] = []
    for part in text.split(","):
        m = re.fullmatch(r"\s*(\d+)\s*(?:-\s*(\d+)\s*)?", part)
        if m is None or int(m[2] or m[1]) < int(m[1]):
            raise argparse.ArgumentTypeError(
                f"{text!r} is not a list of seeds: give e.g. 0-2 or 0,3,5"
            )
        seeds += range(int(m[1]), int(m[2] or m[1]) + 1)
    return list(dict.fromkeys(seeds))


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=500, help="synthetic problems (default 500)")
    ap.add_argument("--seed", type=int, default=0, help="the corpus's seed (default 0)")
    ap.add_argument(
        "--fit-seeds", type=_seed_list, default=[0],
        help="the default fit's seeds, e.g. 0-2 or 0,3 (default 0): which seeds miss moves with "
        "a machine's rounding, so a miss rate over seeds says more than one seed",
    )  # fmt: skip
    ap.add_argument("--limit", type=int, default=None, help="only the first N problems")
    ap.add_argument("--refs-only", action="store_true", help="compute the references and stop")
    ap.add_argument("--workers", type=int, default=1, help="reference processes (default 1)")
    ap.add_argument("--cache", type=Path, default=DEFAULT_CACHE)
    ap.add_argument(
        "--fit-rev", default=None,
        help="evaluate fit_fast from core/fit.py at this git revision (default: the working tree)",
    )  # fmt: skip
    ap.add_argument(
        "--save-problems", type=Path, default=None,
        help="also write the problems to this pickle (to fit the same data under another NumPy)",
    )  # fmt: skip
    ap.add_argument(
        "--problems", type=Path, default=None,
        help="read the problems from a --save-problems pickle instead of building them: another "
        "NumPy builds them a rounding apart, so their data hashes miss the cached references",
    )  # fmt: skip
    ap.add_argument("--rows", type=Path, default=None,
                    help="also write the table's rows (one per problem) to this JSON file")  # fmt: skip
    args = ap.parse_args(argv)

    t = time.perf_counter()
    if args.problems is not None:
        problems = pickle.loads(args.problems.read_bytes())
    else:
        problems = corpus(args.n, args.seed)
    if args.save_problems is not None:
        args.save_problems.parent.mkdir(parents=True, exist_ok=True)
        args.save_problems.write_bytes(pickle.dumps(problems))
    if args.limit is not None:
        problems = problems[: args.limit]
    frames = [p.frames for p in problems]
    print(
        f"[corpus] {len(problems)} problems, {min(frames)}-{max(frames)} frames (median "
        f"{statistics.median(frames):g}), built in {time.perf_counter() - t:.1f} s"
    )
    for kind in sorted({kind_of(p.name) for p in problems}):
        print(f"[corpus]   {kind}: {sum(kind_of(p.name) == kind for p in problems)}")
    t = time.perf_counter()
    refs = references(problems, args.cache, args.workers)
    print(f"[refs] ready in {time.perf_counter() - t:.0f} s")
    if args.refs_only:
        return
    if args.fit_rev is not None:  # a commit, not a name that moves (HEAD, a branch)
        args.fit_rev = subprocess.run(
            ["git", "-C", str(ROOT), "rev-parse", "--verify", f"{args.fit_rev}^{{commit}}"],
            check=True, capture_output=True, text=True,
        ).stdout.strip()  # fmt: skip
    fit_fast = load_fit(args.fit_rev).fit_fast
    rows = []
    for seed in args.fit_seeds:
        rows += evaluate(lambda p, s=seed: fit_fast(p, "C1", rng=s), problems, refs, seed)
    seeds = ", ".join(map(str, args.fit_seeds))
    print(
        f"\ndefault fit: fit_fast(problem, 'C1', rng=seed) (3 starts and the near one; seeds "
        f"{seeds}) of "
        f"core/fit.py at {_source_id(args.fit_rev)}, against the best reference C1 (references: "
        f"{', '.join(sorted({r.get('fit_source', '?') for r in refs.values()}))}; the real "
        f"segments' sweep over seeds: {REAL_SWEEP_REV[:12]})\n"
    )
    print(table(rows))
    if args.rows is not None:
        args.rows.parent.mkdir(parents=True, exist_ok=True)
        args.rows.write_text(json.dumps(rows, indent=0, allow_nan=True))


if __name__ == "__main__":
    main()
