import math
import sys
from pathlib import Path

import numpy as np
import pytest

from core import FitError, Linkage, protocol_paths
from core.batch import fit_many, movement_type, summarise, summary_table, write_summary_csv
from core.cli import EXAMPLE_TRIAL
from core.fit import Scenario, anneal, cross_examine, fit_fast, fit_weights, segment_percent
from core.synthetic import synthetic_reach

L = Linkage.from_stature(1.75)
W = np.array([3.0, 1.0, 1.5, 1.0])
TRUE_SHARES = 100 * W / W.sum()
PATHS = protocol_paths(L)


def resampled(path, frames):
    """bench_fit's trials at another length: ``path`` at ``frames`` evenly spaced samples."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "bench"))
    from bench_fit import resampled as bench_resampled

    return bench_resampled(path, frames)


@pytest.fixture(scope="module")
def exact_trials():
    return [synthetic_reach(L, p.path, W, name=p.code) for p in PATHS]


@pytest.fixture(scope="module")
def noisy_trials():
    return [
        synthetic_reach(L, p.path, W, noise_deg=0.5, rng=11 + i, name=p.code)
        for i, p in enumerate(PATHS)
    ]


# --- recovery -----------------------------------------------------------------------------


@pytest.mark.parametrize("method", ["fast", "anneal"])
def test_both_methods_recover_the_segment_shares_without_noise(exact_trials, method):
    for prob in exact_trials:
        opts = {"early_stop": False} if method == "anneal" else {}
        r = fit_weights(prob, "C1", "4", method, rng=0, **opts)
        assert np.abs(r.segment_percent - TRUE_SHARES).max() < 1.0, (prob.name, r.segment_percent)
        if method == "fast":
            assert np.abs(r.segment_percent - TRUE_SHARES).max() < 1e-4
            assert r.value < 1e-6 and r.identifiable and not r.on_bound


@pytest.mark.parametrize("criterion", ["C1", "C3"])
def test_with_noise_fits_reach_the_true_weights_criterion(noisy_trials, criterion):
    ratios = []
    for prob in noisy_trials:
        at_truth = prob.criterion(criterion, W)
        fast = fit_fast(prob, criterion)
        assert fast.value <= at_truth + 1e-9, prob.name
        ann = anneal(prob, criterion, early_stop=False, rng=1)
        assert fast.value <= ann.value + 1e-9, prob.name  # the fast fitter is never worse
        ratios.append(ann.value / at_truth)
    # The paper's annealing (2000 iterations, steps of +-0.5) often stops above the true
    # weights' criterion: measured here up to 8% (C1) and 3.3x (C3) on single runs. Its
    # median run is close to the truth's value; we assert only that.
    assert np.median(ratios) < 1.02


def test_long_reaches_are_screened_on_a_sampled_copy_and_solved_on_every_frame(monkeypatch):
    """Above COARSE_ABOVE frames the screen and the cheap starts run on the problem sampled
    every ceil((T - 1) / COARSE_FRAMES) frames (first and last kept; never for C2 nor a short
    reach, and a pooled fit's short problems whole); the local solves on every frame find the
    same optimum as a search on every frame (to 0.1%), and what the result reports is the full
    problem's criterion."""
    import core.fit as F

    probs = [synthetic_reach(L, resampled(p.path, n), W, noise_deg=0.5, rng=40 + i, name=p.code)
             for i, (p, n) in enumerate(zip(PATHS[:4], (150, 62, 100, 200)))]  # fmt: skip
    short = synthetic_reach(L, resampled(PATHS[4].path, 45), W, rng=3)
    few = F._coarse_problems([*probs, short], "C1")
    assert few is not None and F._coarse_problems(probs, "C2") is None
    assert F._coarse_problems([short], "C1") is None
    for p, c in zip([*probs, short], few):
        T = len(p.theta)
        step = math.ceil((T - 1) / F.COARSE_FRAMES) if T > F.COARSE_ABOVE else 1
        idx = np.unique(np.r_[np.arange(0, T, step), T - 1])
        assert (22 <= len(idx) <= F.COARSE_FRAMES + 2) or T <= F.COARSE_ABOVE
        np.testing.assert_array_equal(c.theta, p.theta[idx])
        np.testing.assert_array_equal(c.hand_path, p.hand_path[idx])
    screened = []
    batch = F._FastObjective.descend_batch

    def spy(fo, X0, *args):
        screened.append(len(fo.obj.problem.theta))
        return batch(fo, X0, *args)

    monkeypatch.setattr(F._FastObjective, "descend_batch", spy)
    sampled = [fit_fast(p, "C1") for p in probs]
    assert screened == [len(c.theta) for c in few[:4]]  # the cheap starts ran on the copies
    monkeypatch.setattr(F, "COARSE_ABOVE", 10**9)  # every frame throughout
    full = [fit_fast(p, "C1") for p in probs]
    assert screened[4:] == [len(p.theta) for p in probs]
    for p, a, b in zip(probs, sampled, full):
        assert a.value <= b.value * 1.001 + 1e-9, (p.name, a.value, b.value)
        assert a.value == pytest.approx(p.criterion("C1", a.weights), rel=1e-9)


def test_a_best_that_stands_out_is_not_searched_again_and_one_alone_among_near_rivals_is():
    """Only one of several starts reached the best: that is a sign of many narrow basins (the
    population search runs, and without it the result says so) only if another start ended
    within LONE_APART times as high. On a smooth trial whose other starts' loose solves
    stopped far above, the population search no longer runs (it found nothing lower there,
    and at 150 frames it made the fit cost 0.4x the annealing instead of 0.09x)."""
    import core.fit as F

    ms = F._MultiStart(None, None)
    a, b = np.zeros(4), np.array([2.0, 0.0, 0.0, 0.0])  # two basins (weight ratio e^2 apart)
    ms.results = [(1.0, a), (F.LONE_APART * 1.01, b), (9.0, b)]
    assert not ms.lone() and not ms.rugged()
    ms.results = [(1.0, a), (F.LONE_APART * 0.99, b), (9.0, b)]
    assert ms.lone() and ms.rugged()
    ms.results.append((1.005, a + 0.01))  # another start reached it: not alone
    assert not ms.lone() and not ms.rugged()
    ms.near = {3}  # unless it was the near start, chosen beside another by design
    assert ms.agreeing() == 1 and ms.lone() and ms.rugged()
    note = ms.notes(1.0, True)[0]  # which the note leaves out
    assert note.startswith("only 1 of 3 starts") and "the others ended 197% or more" in note
    ms.results[3] = (0.9, a + 0.01)  # the near start found the best: it counts, alone
    assert ms.agreeing() == 2 and not ms.lone()

    # bench_fit's 150-frame trial 3: its other starts stop 4.5 times as high and more
    p = synthetic_reach(L, resampled(PATHS[3].path, 150), W, noise_deg=0.5, rng=303)
    r = fit_fast(p, "C1")
    assert r.evaluations < F.DE_POPULATION * F.DE_GENERATIONS and not r.possibly_local
    g = fit_fast(p, "C1", search="global")  # what the population search would have found
    assert g.evaluations > F.DE_POPULATION * F.DE_GENERATIONS
    assert r.value <= g.value * 1.001, (r.value, g.value)


def test_the_extra_start_is_another_basin_and_counts_as_near_only_beside_a_chosen_one(
    monkeypatch,
):
    """Beside the 3 distinct starts the fit solves the best cheap end 25% apart from each of
    them; only where it lies within their factor of 2 of one (beyond a ridge from it, maybe)
    is it the near start, which does not count as agreeing with the best. On the bench's
    smooth 25-frame trials both happen."""
    import core.fit as F

    seen = []
    real_local = F._MultiStart.local

    def spy(self, seeds):
        if not self.results:  # the first call: the chosen starts and the extra one
            seen.append((list(seeds), set(self.near)))
        return real_local(self, seeds)

    monkeypatch.setattr(F._MultiStart, "local", spy)
    for i in range(12):
        p = synthetic_reach(L, resampled(PATHS[i].path, 25), W, noise_deg=0.5, rng=300 + i)
        fit_fast(p, "C1")
    kinds = set()
    for seeds, near in seen:
        *chosen, extra = seeds
        assert len(chosen) == 3 and all(F._apart(extra, c, F.NEAR_APART) for c in chosen)
        beside = any(not F._apart(extra, c, 2.0) for c in chosen)
        assert near == ({3} if beside else set())
        kinds.add(beside)
    assert kinds == {True, False}


def test_a_population_search_that_found_nothing_lower_says_so_last_and_raises_no_flag():
    """bench_fit's smooth 25-frame trials: on some of them, with some seeds, only the best of
    the three starts reaches the optimum and another stops about twice as high (within
    LONE_APART, so the check calls the criterion rugged); the population search then finds
    nothing lower. The result is not flagged, and its last note says why the search ran, what
    it found and that a lower optimum is not ruled out. Which trials and seeds end this way
    moves with rounding (trial 10 with seed 0 on an AVX2 machine; trial 4 with seed 0 and
    trial 10 with seed 3 on an AVX-512 one), so the first of them that does is taken."""
    import core.fit as F

    def searched():
        for i in (10, 4, 6, 8):
            p = synthetic_reach(L, resampled(PATHS[i].path, 25), W, noise_deg=0.5, rng=300 + i)
            for seed in range(4):
                r = fit_fast(p, "C1", rng=seed)
                if r.evaluations > F.DE_POPULATION * F.DE_GENERATIONS:  # the search ran
                    return p, r
        pytest.fail("no trial and seed called for the population search")

    p, r = searched()
    assert not r.possibly_local
    last = r.notes[-1]
    assert (
        last.startswith("the criterion looked rugged, a global search (")
        and "not ruled out" in last
    )
    assert sum("global search" in n for n in r.notes) == 1
    g = fit_fast(p, "C1", search="global", rng=1)  # another seed's search: nothing lower either
    assert r.value <= g.value * 1.001, (r.value, g.value)


# --- the paper's annealing schedule ---------------------------------------------------------


def test_temperature_doubles_until_two_worse_accepted_then_cools(noisy_trials):
    r = anneal(noisy_trials[0], "C3", early_stop=False, record=True, max_iterations=300)
    T = r.history["temperature"]
    worse = r.history["accepted_worse"]
    switch = int(np.argmax(worse >= 2))  # first iteration with two worse accepted
    assert worse[switch] == 2 and switch < 20
    expected = [20.0]
    for i in range(len(T)):
        expected.append(expected[-1] * (0.99 if worse[i] >= 2 else 2.0))
    np.testing.assert_allclose(T, expected[1:], rtol=1e-12)
    assert switch >= 1  # two worse candidates need at least two iterations
    assert T[switch - 1] == pytest.approx(20.0 * 2.0**switch)
    assert np.all(np.diff(r.history["best"]) <= 0)  # best never gets worse


def test_runs_to_the_iteration_limit_as_the_paper_counts(noisy_trials):
    r = anneal(noisy_trials[0], "C1", early_stop=False)
    assert r.exit_reason == "max_iterations"
    assert r.iterations == 2000 and r.evaluations == 2000  # X0 and candidates at i = 1..1999
    assert r.accepted >= r.accepted_worse >= 2
    assert np.all(np.isfinite(r.weights)) and np.all(r.weights > 0)


def test_early_stop_at_the_papers_thresholds(exact_trials):
    for crit, limit in (("C1", 0.8), ("C2", 0.2), ("C3", 0.8)):
        r = anneal(exact_trials[4], crit)
        assert r.exit_reason == "threshold" and r.value < limit
        assert r.iterations < 2000
    r = anneal(exact_trials[4], "C1", threshold=1e-9, t_exit=1e3)
    assert r.exit_reason == "temperature"


def test_annealing_is_seeded_and_stoppable(noisy_trials):
    prob = noisy_trials[2]
    a = anneal(prob, "C3", rng=5, max_iterations=200)
    b = anneal(prob, "C3", rng=5, max_iterations=200)
    c = anneal(prob, "C3", rng=6, max_iterations=200)
    np.testing.assert_array_equal(a.weights, b.weights)
    assert a.value == b.value and not np.array_equal(a.weights, c.weights)
    seen = []

    def stop_after_50(i, best_w, best_v):
        seen.append((i, best_v))
        return i >= 50

    r = anneal(prob, "C3", callback=stop_after_50, early_stop=False)
    assert r.exit_reason == "callback" and r.iterations == 50 and seen[-1][0] == 50
    assert r.value == pytest.approx(seen[-1][1])


def test_every_constant_is_a_parameter(noisy_trials):
    r = anneal(noisy_trials[0], "C1", t0=5.0, heating=1.0, cooling=0.5, step=0.1, max_iterations=40,
               early_stop=False, record=True)  # fmt: skip
    np.testing.assert_allclose(r.history["temperature"], 5.0 * 0.5 ** np.arange(1, 40))
    with pytest.raises(FitError):
        anneal(noisy_trials[0], "C1", cooling=1.5)
    with pytest.raises(FitError, match="C4"):
        anneal(noisy_trials[0], "C4")


# --- scenarios ------------------------------------------------------------------------------


def test_seven_parameters_fit_at_least_as_well_as_four(noisy_trials):
    prob = noisy_trials[0]
    four = fit_fast(prob, "C1", "4")
    seven = fit_fast(prob, "C1", "7")
    assert seven.value <= four.value + 1e-6
    assert seven.scenario.names == tuple(f"theta{i}" for i in range(1, 8))
    assert len(seven.weights) == 7


def test_custom_grouping_held_and_fixed_weights(exact_trials):
    prob = exact_trials[0]
    held = Scenario((0, 0, -1, 1, 1, 2, 2), ("torso", "upper arm", "forearm"))
    r = fit_fast(prob, "C1", held)
    assert math.isinf(r.weights[2]) and np.isnan(r.segment_percent[1])
    pred = prob.predict_open_loop(np.where(np.isinf(r.weights), 1.0, r.weights))  # sanity: finite
    assert np.all(np.isfinite(pred))
    q = held.q([1.0, 2.0, 3.0])
    assert q[2] == 0.0 and q[0] == 1.0
    fixed = Scenario(
        (0, 0, 1, 2, 2, 3, 3), ("torso", "clavicle", "upper arm", "forearm"), fixed={1: 1.0}
    )
    r = fit_fast(prob, "C1", fixed)
    assert np.abs(r.segment_percent - TRUE_SHARES).max() < 1e-3
    assert Scenario.parse("0,0,1,2,2,3,-1").groups[-1] == -1
    with pytest.raises(FitError, match="7 angles"):
        Scenario((0, 1), ("a", "b"))
    with pytest.raises(FitError, match="nothing to fit"):
        Scenario((0,) * 7, ("all",), fixed={0: 1.0})


def test_segment_percent_is_figure_10():
    np.testing.assert_allclose(segment_percent(W[[0, 0, 1, 2, 2, 3, 3]]), TRUE_SHARES)


# --- the fast fitter's diagnostics ---------------------------------------------------------


def test_unidentified_and_bound_weights_are_flagged():
    # A trial made with the forearm nearly locked: past some weight, the criterion is flat.
    prob = synthetic_reach(L, PATHS[0].path, [1.0, 1.0, 1.0, 1e5])
    r = fit_fast(prob, "C1")
    assert r.unidentified == ("forearm",) and not r.identifiable
    assert any("forearm" in n and "not identified" in n for n in r.notes)
    # With a narrow allowed range the same fit ends on the bound and says so.
    r = fit_fast(prob, "C1", ratio_range=10.0)
    assert "forearm" in r.on_bound
    assert r.weights.max() / r.weights.min() <= 10.0 * (1 + 1e-9)
    assert any("1:10 range" in n for n in r.notes)
    # A well-posed trial has neither.
    good = fit_fast(synthetic_reach(L, PATHS[0].path, W), "C1")
    assert good.identifiable and not good.unidentified and not good.on_bound


def test_equally_good_distinct_weights_are_reported():
    # A 1 cm movement buried in 3 deg of noise: the weights hardly change the criterion.
    p = PATHS[4].path
    tiny = p[0] + (p - p[0]) * 0.03
    prob = synthetic_reach(L, tiny, W, noise_deg=3.0, rng=2)
    r = fit_fast(prob, "C1", starts=6, rng=0)
    assert len(r.starts) >= 6  # the starts asked for, and a global search's if it ran
    assert not r.identifiable and np.nanmax(r.spread_percent) > 5.0
    assert any("not identified" in n for n in r.notes)


def test_prior_pulls_towards_a_strategy_and_states_its_cost(noisy_trials):
    prob = noisy_trials[6]
    prior = np.array([1.0, 1.0, 1.0, 1.0])
    free = fit_fast(prob, "C1")
    pulled = fit_fast(prob, "C1", prior=prior, prior_strength=2.0)
    d_free = np.abs(free.segment_percent - 25.0).sum()
    d_pulled = np.abs(pulled.segment_percent - 25.0).sum()
    assert d_pulled < d_free
    assert pulled.value >= free.value - 1e-9
    note = [n for n in pulled.notes if "prior costs" in n]
    assert note and f"{pulled.value:.3f} with it" in note[0]


def test_prior_of_segment_weights_for_the_seven_angle_scenario(noisy_trials):
    prob = noisy_trials[6]
    free = fit_fast(prob, "C1", "7")
    pulled = fit_fast(prob, "C1", "7", prior=[1.0, 1.0, 1.0, 1.0], prior_strength=5.0)
    assert np.ptp(np.log(pulled.weights)) < np.ptp(np.log(free.weights))
    assert any("prior costs" in n for n in pulled.notes)
    with pytest.raises(FitError, match="prior needs"):
        fit_fast(prob, "C1", "4", prior=[1.0, 2.0], prior_strength=1.0)


def test_fast_fitter_is_seeded(noisy_trials):
    a = fit_fast(noisy_trials[1], "C1", rng=3)
    b = fit_fast(noisy_trials[1], "C1", rng=3)
    np.testing.assert_array_equal(a.weights, b.weights)
    assert a.starts == b.starts


def test_cross_examination_table(noisy_trials):
    xe = cross_examine(noisy_trials[5])
    assert xe.table.shape == (3, 3) and xe.chosen in ("C1", "C2", "C3")
    for i, c in enumerate(("C1", "C2", "C3")):
        assert xe.table[i, i] == pytest.approx(xe.fits[c].value)
        # each fit is (nearly) the best at its own criterion
        assert xe.table[i, i] <= xe.table[:, i].min() * 1.01
    assert xe.result is xe.fits[xe.chosen]
    assert xe.rows()[0][0] == "fitted with"


def test_cross_examination_of_some_criteria_lists_the_fits_it_made(noisy_trials):
    # was: rows() looped over every criterion and raised KeyError: 'C2'
    xe = cross_examine(noisy_trials[5], criteria=("C1", "C3"))
    rows = xe.rows()
    assert [r[0].rstrip(" *") for r in rows[1:]] == ["C1", "C3"] and len(rows) == 3


# --- batch ---------------------------------------------------------------------------------


def test_batch_is_parallel_seeded_and_summarised(noisy_trials, tmp_path):
    one = fit_many(noisy_trials, "C1", jobs=1)
    two = fit_many(noisy_trials, "C1", jobs=2)
    assert [i.name for i in one] == [p.code for p in PATHS]
    for a, b in zip(one, two):
        np.testing.assert_array_equal(a.result.weights, b.result.weights)
    assert [i.movement for i in one] == ["AP"] * 4 + ["ML"] * 4 + ["UD"] * 4
    summary = summarise(one)
    c1 = [i.result.criteria["C1"] for i in one]
    assert summary["all"]["C1"]["mean"] == pytest.approx(np.mean(c1))
    assert summary["all"]["C1"]["sd"] == pytest.approx(np.std(c1, ddof=1))
    assert summary["all"]["C1"]["median"] == pytest.approx(np.median(c1))
    assert summary["ML"]["C3"]["n"] == 4
    np.testing.assert_allclose(
        summary["AP"]["segment_percent"],
        np.mean([i.result.segment_percent for i in one[:4]], axis=0),
    )
    text = summary_table(summary)
    assert "C2 (deg/frame)" in text and "torso" in text
    out = tmp_path / "summary.csv"
    write_summary_csv(out, one, summary)
    rows = out.read_text().splitlines()
    assert rows[0].startswith("row,name") and sum(r.startswith("trial,") for r in rows) == 12


def test_batch_reports_bad_files_without_stopping(tmp_path):
    bad = tmp_path / "UD99.csv"
    bad.write_text("nonsense\n")
    items = fit_many([EXAMPLE_TRIAL, bad], "C1", jobs=1)
    assert items[0].result is not None and items[1].result is None and "time" in items[1].error
    assert movement_type("s2_ML34.c3d") == "ML" and movement_type("walk.c3d") == "other"
    # the code on its own, not the AP of "capture" or the UD of "study"
    assert [movement_type(n) for n in ("ML12_capture.c3d", "study_01.csv", "reach_ud.trc",
                                       "capture.c3d", "AP13")] == ["ML", "other", "UD", "other", "AP"]  # fmt: skip
    assert [movement_type(n) for n in ("subjAP01.c3d", "reachML", "STUDY", "cAPture")] == [
        "AP", "ML", "other", "other"]  # fmt: skip


def test_the_notes_users_read(noisy_trials):
    from core.fit import Scenario, _diagnose, _FastObjective, _log_bounds, _Objective

    problem = noisy_trials[0]
    sc = Scenario.parse("4")
    lo, hi, fixed = _log_bounds(sc, 1000.0)
    fo = _FastObjective(_Objective(problem, sc, "C1"), sc, lo, hi, fixed, None, 0.0, True)
    x = (lo + hi) / 2
    v = fo.penalised(x, False)
    # a second start as good with other shares: not identifiable, and said so
    other = x + np.array([2.0, -2.0, 0.0, 0.0])
    d = _diagnose(fo, [(v, x), (v * 1.001, other)], x, v, "C1", 1000.0, 0.02)
    assert not d.identifiable and any("starts fit within 2%" in n for n in d.notes)
    assert d.spread_percent.max() > 5
    # weights spanning the whole range: the ones on a bound are named
    edge = np.array([lo[0], hi[0], (lo[0] + hi[0]) / 2, (lo[0] + hi[0]) / 2])
    d = _diagnose(fo, [(fo.penalised(edge, False), edge)], edge, fo.penalised(edge, False), "C1",
                  1000.0, 0.02)  # fmt: skip
    assert set(d.on_bound) == {"torso", "clavicle"}
    assert any("span the whole 1:1000 range" in n for n in d.notes)
    # a well-determined fit says nothing
    good = fit_fast(problem, "C1", rng=0)
    assert good.identifiable and not good.notes


def test_a_result_for_given_weights(noisy_trials):
    from core.fit import FitResult

    prob = noisy_trials[0]
    r = FitResult.from_weights(prob, W)
    assert r.value == pytest.approx(prob.criterion("C1", W)) and r.method == "given"
    assert np.allclose(r.segment_percent, TRUE_SHARES)
    held = FitResult.from_weights(prob, [3.0, 3.0, 1.0, 1.5, 1.5, np.inf, 1.0], "C3")
    assert np.isinf(held.weights[5]) and held.value == pytest.approx(
        prob.criterion("C3", [3.0, 3.0, 1.0, 1.5, 1.5, np.inf, 1.0])
    )


@pytest.mark.parametrize(
    "scenario",
    [
        "4",
        "7",
        Scenario((0, 0, 0, 1, 1, 1, 1), ("a", "b")),
        Scenario((0, 0, 1, 2, 2, 3, 3), ("a", "b", "c", "d"), {1: 2.5}),
        Scenario((0, 0, 1, 2, 2, -1, 3), ("a", "b", "c", "d"), {0: 0.5}),
    ],
    ids=["4", "7", "2", "fixed", "held+fixed"],
)
def test_the_batched_bounded_steps_are_the_row_by_row_ones_to_the_bit(exact_trials, scenario):
    """The cheap starts' projected Newton steps, all rows at once, equal the local solve's step
    row by row, exactly: rows on the 1:ratio bound (or a fixed weight's box) whose step would
    push weights past it, rows whose matrix is singular or not finite, rows not live."""
    from core.fit import RATIO_RANGE, _FastObjective, _log_bounds, _Objective

    sc = Scenario.parse(scenario)
    lo, hi, fixed = _log_bounds(sc, RATIO_RANGE)
    fo = _FastObjective(_Objective(exact_trials[0], sc, "C1"), sc, lo, hi, fixed, None, 0.0, True)
    rng = np.random.default_rng(7)
    k, held_rows, stuck_rows = len(lo), 0, 0
    for trial in range(60):
        n = int(rng.integers(1, 25))
        X = np.array([fo._recentre(x) for x in rng.uniform(lo, hi, (n, k))])
        on = rng.random(n) < 0.7  # on the bound: the whole span used, or a box's edge
        X[on, 0], X[on, -1] = lo[0], hi[0]
        corner = rng.random(n) < 0.3  # every weight on a bound (the screen's box corners)
        X[corner] = np.where(rng.random((int(corner.sum()), k)) < 0.5, lo, hi)
        B = rng.normal(size=(n, k, k))
        A = B @ B.transpose(0, 2, 1) + 1e-3 * np.eye(k)
        A[0] = 0.0 if trial % 7 == 0 else A[0]
        A[-1, 0, 0] = np.nan if trial % 11 == 0 else A[-1, 0, 0]
        g = rng.normal(size=(n, k)) * 10.0 ** rng.integers(-1, 2, (n, 1))
        live = rng.random(n) < 0.9
        got = fo._bounded_steps(X, A, g, live)
        want = np.array([fo._bounded_step(x, a, b) if ok else np.zeros(k)
                         for x, a, b, ok in zip(X, A, g, live)])  # fmt: skip
        assert np.array_equal(got, want, equal_nan=True), trial
        with np.errstate(invalid="ignore"):
            plain = np.linalg.solve(A[1:-1] + 1e-9 * np.eye(k), -g[1:-1, :, None])[:, :, 0]
        held_rows += int(np.sum(np.any(np.abs(want[1:-1] - plain) > 1e-6, axis=1)))
        stuck_rows += int(np.sum(np.all(want[1:-1] == 0.0, axis=1) & live[1:-1]))
    assert held_rows > 50  # the active set held weights in many rows
    assert stuck_rows > 0  # and in some, every weight: a zero step


def test_the_distinct_seeds_are_the_best_candidates_a_factor_of_2_apart():
    """Greedy in the order of the values (ties in the given order, non-finite ones never): a
    candidate is taken when each weight ratio differs by more than a factor of 2 (or the factor
    given: the near start's 1.25) from every one taken before it and from each of ``taken``,
    checked here one pair at a time."""
    from core.fit import NEAR_APART, _distinct_seeds

    def one_by_one(X, V, count, taken, factor):
        out, others = [], [t - t.mean() for t in taken]
        for i in np.argsort(V, kind="stable"):
            if len(out) >= count or not math.isfinite(V[i]):
                break
            c = X[i] - X[i].mean()
            if all(np.max(np.abs(c - o)) > math.log(factor) for o in others):
                out.append(X[i])
                others.append(c)
        return out

    rng = np.random.default_rng(5)
    picked = 0
    for trial in range(400):
        n, k = int(rng.integers(1, 80)), int(rng.integers(1, 8))
        X = rng.uniform(0.0, float(rng.choice([0.5, 3.0, 7.0])), (n, k))
        V = np.round(rng.uniform(0.0, 1.0, n), int(rng.integers(1, 4)))  # with ties
        V[rng.random(n) < 0.1] = np.inf
        V[rng.random(n) < 0.05] = np.nan
        taken = [rng.uniform(0.0, 3.0, k) for _ in range(int(rng.integers(0, 3)))]
        count = int(rng.integers(0, 25))
        if trial % 2:
            got, want = _distinct_seeds(X, V, count, taken), one_by_one(X, V, count, taken, 2.0)
        else:
            got = _distinct_seeds(X, V, count, taken, NEAR_APART)
            want = one_by_one(X, V, count, taken, NEAR_APART)
        assert len(got) == len(want) and all(map(np.array_equal, got, want)), trial
        picked += len(got)
    assert picked > 400


def test_a_population_search_asked_for_says_so_and_comes_last(noisy_trials):
    """search='global' runs the population search without finding the criterion rugged: its
    note says it was asked for, and stays the last note (after the prior's cost)."""
    r = fit_fast(noisy_trials[0], "C1", search="global", prior=[3, 1, 1.5, 1], prior_strength=0.1)
    said = [n for n in r.notes if "global search" in n]
    assert said and said[0].startswith("as asked, a global search") and said[0] == r.notes[-1]
    assert any("prior costs" in n for n in r.notes)
    assert not fit_fast(noisy_trials[0], "C1", search="local").notes  # no search, no note


def test_cross_examination_progress_ends_each_criterion_with_its_last_start():
    """The progress of a cross-examination steps through each criterion's share by its
    starts' solves (the 3 asked for and the extra one: a quarter each), reaching the share's
    end at the last of them, not a solve before (a population search's solves then stay
    there). The path of finite differences (and of a range of motion) has no extra start: a
    third each."""
    p = synthetic_reach(L, PATHS[3].path, W, noise_deg=0.5, rng=303)
    for options, solves in (({}, 4), ({"derivatives": "finite"}, 3)):
        fractions: list[float] = []
        cross_examine(p, progress=lambda f, best, out=fractions: out.append(f) and False,
                      **options)  # fmt: skip
        for k in range(3):
            mine = [f for f in fractions if k / 3 < f <= (k + 1) / 3 + 1e-12]
            want = [(k + i / solves) / 3 for i in range(1, solves + 1)]
            assert mine[:solves] == pytest.approx(want), (options, fractions)
