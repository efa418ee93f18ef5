"""Strategies that transfer: pooled fits, the strategy model, AUTO, cross-validation, --side
auto, and studies on a Dask cluster that give the local pool's numbers."""

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from core import ErgoReachError, Linkage, protocol_paths
from core.cli import main
from core.criteria import ReachProblem
from core.fit import fit_fast, fit_pooled
from core.kinematics import forward_kinematics, wrist_position
from core.paths import SEATED_POSTURE, minimum_jerk_path
from core.predict import predict
from core.readers import read_trial
from core.strategies import STRATEGY_PRESETS
from core.strategy_model import (
    FEATURES,
    StrategyModel,
    auto_strategy,
    movement_of,
    reach_features,
    strategy_for_reach,
)
from core.synthetic import synthetic_reach
from core.trials import TrialOptions, prepare_trial
from core.validate import METHODS, validate

L = Linkage.from_stature(1.75)
DATA = Path(__file__).resolve().parents[3] / "shared" / "data"
TENNIS = DATA / "kineticstoolkit" / "kinematics_tennis_serve.c3d"
TH0 = np.array(SEATED_POSTURE)
#: The truth of the synthetic population: torso and clavicle trade places with the target's
#: forward direction, the torso stiffens for high targets, the upper arm for targets on the
#: right, the forearm for far ones.
TRUE_COEF = np.zeros((4, 8))
TRUE_COEF[0, 1], TRUE_COEF[1, 1], TRUE_COEF[0, 2] = -1.0, 0.8, 0.8
TRUE_COEF[2, 0], TRUE_COEF[3, 3] = 0.6, 0.5
TRUTH = StrategyModel(
    np.array([0.8, -0.6, 0.2, -0.4]), TRUE_COEF, np.zeros(8), np.ones(8), 0.0, 0, "truth"
)
NOISE_DEG = 0.5


def population(n: int, seed: int = 0) -> list[ReachProblem]:
    """Reaches to random targets, each made open loop with the truth's weights for its target,
    then 0.5 deg of measurement noise."""
    rng = np.random.default_rng(seed)
    h0 = wrist_position(L, TH0)
    out: list[ReachProblem] = []
    while len(out) < n:
        target = h0 + rng.uniform([-0.35, 0.05, -0.2], [0.35, 0.45, 0.4])
        if np.linalg.norm(target) > 0.9 * L.max_reach:
            continue
        path = minimum_jerk_path(h0, target, 1.0, 25.0)
        pred = predict(L, TH0, path, TRUTH.weights(reach_features(L, TH0, target)))
        if pred.max_hand_error > 0.02:  # the open loop drifts: not a clean reach
            continue
        theta = pred.theta.copy()
        theta[1:] += np.radians(NOISE_DEG) * rng.standard_normal(theta[1:].shape)
        out.append(ReachProblem(L, theta, path, name=f"t{len(out):02d}"))
    return out


@pytest.fixture(scope="module")
def study():
    probs = population(14)
    return probs, validate(probs, jobs=1)


def test_the_strategy_model_is_recovered_and_predicts_near_the_noise_floor(study):
    probs, res = study
    s = res["summary"]
    print(json.dumps(s["median"], indent=0))
    # own fits reach the noise floor (mean |N(0, 0.5 deg)| = 0.4 deg); the model predicts the
    # held-out reaches almost as well, and far better than any fixed strategy
    assert s["median"]["own"] < 0.45
    assert s["median"]["model"] < 1.15 * s["median"]["own"]
    assert s["better_than_equal"]["model"] == 1.0
    for m in ("equal", "AP", "ML", "UD", "auto", "pooled"):
        assert s["median"]["model"] < 0.6 * s["median"][m], m
    # the coefficients (on the raw features) are the truth's, centred over the segments
    model = StrategyModel.from_dict(res["model"])
    want = TRUE_COEF - TRUE_COEF.mean(axis=0)
    got = model.coef / model.scale
    for j in range(5):  # the continuous features; the one-hot types are collinear with them
        assert np.abs(got[:, j] - want[:, j]).max() < 0.25, (FEATURES[j], got[:, j], want[:, j])


def test_validate_json_holds_each_held_out_trial_and_the_summary(study):
    probs, res = study
    assert [r["trial"] for r in res["held_out"]] == [p.name for p in probs]
    for r in res["held_out"]:
        assert set(r["c1"]) == set(METHODS)
        assert r["c1"]["own"] <= min(r["c1"].values()) + 0.05  # own fit is the lower bound
    assert set(res["summary"]) >= {"trials", "groups", "median", "mean", "better_than_equal"}
    json.dumps(res)  # standard JSON
    with pytest.raises(ErgoReachError, match="at least 2"):
        validate(probs[:1])
    with pytest.raises(ErgoReachError, match="2 groups"):
        validate(probs[:3], ["a", "a", "a"])


def test_pooled_fit_is_one_weight_set_for_the_mean_criterion():
    paths = protocol_paths(L)
    W = [3.0, 1.0, 1.5, 1.0]
    probs = [synthetic_reach(L, paths[i].path, W, noise_deg=0.5, rng=i) for i in (0, 4, 8)]
    r = fit_pooled(probs)
    shares = 100 * np.array(W) / sum(W)
    assert np.abs(r.segment_percent - shares).max() < 1.5
    mean_c1 = np.mean([p.criterion("C1", r.weights) for p in probs])
    assert r.value == pytest.approx(mean_c1) and r.criteria["C1"] == pytest.approx(mean_c1)
    # no weight set beats it on the mean criterion: not the truth, not one trial's own fit
    assert r.value <= np.mean([p.criterion("C1", W) for p in probs]) + 1e-9
    own = fit_fast(probs[0]).weights
    assert r.value <= np.mean([p.criterion("C1", own) for p in probs]) + 1e-9
    with pytest.raises(ErgoReachError, match="list of trials"):
        fit_pooled(probs[0])


def test_movement_types_follow_the_model_axes():
    # x is the subject's right (ML), y anterior (AP), z up (UD): MODEL.md section 1
    assert movement_of([0.3, 0.1, 0.05]) == "ML"
    assert movement_of([-0.05, 0.4, 0.1]) == "AP"
    assert movement_of([0.1, -0.1, -0.5]) == "UD"
    h0 = wrist_position(L, TH0)
    assert auto_strategy(h0, h0 + [0, 0, 0.4]) is STRATEGY_PRESETS["UD"]
    with pytest.raises(ErgoReachError, match="non-zero"):
        movement_of([0, 0, 0])
    # the features: a target straight above the acromion points up, at its own height ratio
    shoulder = forward_kinematics(L, TH0)[2]
    f = reach_features(L, TH0, shoulder + [0, 0, 0.3])
    assert f[:3] == pytest.approx([0, 0, 1]) and f[3] == pytest.approx(0.3 / (L.l3 + L.l4))
    assert f[4] == pytest.approx((shoulder[2] + 0.3) / shoulder[2])


def test_strategy_model_json_round_trip_and_refusals(tmp_path, study):
    _, res = study
    model = StrategyModel.from_dict(res["model"])
    path = tmp_path / "m.json"
    model.save(path)
    back = StrategyModel.load(path)
    f = reach_features(L, TH0, wrist_position(L, TH0) + [0.1, 0.3, 0.1])
    assert np.allclose(back.weights(f), model.weights(f))
    # a reach far outside the training set still gets weights within the 1:1000 range
    assert model.weights(f * 50).max() <= 1000.0 + 1e-9
    bad = dict(res["model"], coef=[[1, 2]])
    path.write_text(json.dumps(bad))
    with pytest.raises(ErgoReachError, match="coef"):
        StrategyModel.load(path)
    path.write_text("{")
    with pytest.raises(ErgoReachError, match="not a readable"):
        StrategyModel.load(path)
    with pytest.raises(ErgoReachError, match="no such"):
        StrategyModel.load(tmp_path / "none.json")
    # another version, or other features: each says which (it said "version 1 ... is not the
    # version 1 this ErgoReach reads" of a model whose features were wrong)
    with pytest.raises(ErgoReachError, match="version 99, but this ErgoReach reads version"):
        StrategyModel.from_dict(dict(res["model"], version=99))
    with pytest.raises(ErgoReachError, match=r"its features \['x'\] are not the"):
        StrategyModel.from_dict(dict(res["model"], features=["x"]))
    # edited by hand: tracebacks, a NaN weight, or a model saved as non-standard JSON before
    for change, words in (
        ({"features": None}, "its features None are not the"),
        ({"trials": 1e400}, "a field is missing or not a number"),
        ({"ridge": float("nan"), "trials": -5}, "ridge must be a finite number >= 0"),
        ({"scale": [1e-320] + res["model"]["scale"][1:]}, "scale must be at least 1e-09"),
        ({"version": True}, "version True, but this ErgoReach reads version 1"),
    ):
        with pytest.raises(ErgoReachError, match=words):
            StrategyModel.from_dict(dict(res["model"], **change))
    huge = StrategyModel.from_dict(dict(res["model"], coef=[[1e308] * len(FEATURES)] * 4))
    with pytest.raises(ErgoReachError, match="gives no finite weights for this reach"):
        huge.weights(f * 1e10)


def test_auto_reads_the_reach_of_the_grip_point_and_of_a_hand_already_there(tmp_path):
    """AUTO measured the wrist's move: fingertips sent 15 cm straight up read as a forward
    reach (AP); a target where the hand already is stopped a whole targets run."""
    from core.linkage import grip_linkage
    from core.strategy_model import strategy_for_reach

    tips = grip_linkage(L, "fingertips")
    above = wrist_position(tips, SEATED_POSTURE) + [0.0, 0.0, 0.15]
    out = tmp_path / "up.json"
    target = ",".join(f"{v:.6f}" for v in above)
    assert main(["reach", "--target", target, "--grip", "fingertips", "--preset", "AUTO",
                 "--out", str(tmp_path / "up.csv"), "--json", str(out)]) == 0  # fmt: skip
    weights = json.loads(out.read_text())["targets"][0]["weights"]
    assert weights == pytest.approx(STRATEGY_PRESETS["UD"].weights.tolist())
    here = wrist_position(L, SEATED_POSTURE)
    assert strategy_for_reach("AUTO", L, SEATED_POSTURE, here).name == "AP"


def test_a_study_refuses_a_still_hand_and_one_reach_given_twice(tmp_path):
    """A trial whose hand does not move ended a validate run after every fit; the same
    recording in two formats (the box lift's C3D and CSV) trained its own held-out
    prediction (pooled = model = own)."""
    from core.validate import study_problems

    still, moved = tmp_path / "still.csv", tmp_path / "moved.csv"
    assert main(["synth", str(moved), "--code", "AP13", "--seed", "1"]) == 0
    rows = moved.read_text().splitlines()
    first = rows[1].split(",")
    still.write_text(
        "\n".join([rows[0]] + [",".join([r.split(",")[0], *first[1:]]) for r in rows[1:]]) + "\n"
    )
    with pytest.raises(
        ErgoReachError, match="still.csv: the hand moves 0.0 mm at most, which is no reach to fit"
    ):
        study_problems([moved, still])
    # a batch lists it among the trials that could not be fitted (it counted as a perfect fit)
    from core.batch import fit_many

    items = fit_many([moved, still], "C1", jobs=1)
    assert [it.error.startswith("still: the hand moves 0.0 mm") for it in items] == [False, True]
    # one synthetic reach on two bodies: the same angles, hands 79 mm apart, two trials
    bodies = [tmp_path / f"s{m}.csv" for m in ("1.6", "1.8")]
    for path, stature in zip(bodies, ("1.6", "1.8")):
        assert main(["synth", str(path), "--stature", stature, "--noise-mm", "0"]) == 0
    assert len(study_problems(bodies)[0]) == 2
    copy = tmp_path / "copy.csv"
    copy.write_bytes(moved.read_bytes())
    with pytest.raises(ErgoReachError, match="hold the same reach"):
        study_problems([moved, copy])
    if DATA.is_dir():
        box = DATA / "pyomeca-irsst-boxlift"
        with pytest.raises(
            ErgoReachError, match="markers.csv and .*markers_analogs.c3d hold the same"
        ):
            study_problems(
                [box / "markers_analogs.c3d", box / "markers.csv"], TrialOptions(cut=True, rate=25)
            )


@pytest.mark.skipif(not DATA.is_dir(), reason="shared real data absent")
def test_a_file_named_like_a_labelled_subject_is_its_own_in_either_order(tmp_path):
    """A file without labels named Daphnee.c3d was merged with the box lift's subject Daphnee
    when it came first ("needs at least 2 groups"), and kept apart when it came second."""
    from core.validate import study_problems

    named = tmp_path / "Daphnee.c3d"
    named.write_bytes(
        Path(__file__).resolve().parents[2].joinpath("assets", "example_reach.c3d").read_bytes()
    )
    box = DATA / "pyomeca-irsst-boxlift" / "markers_analogs.c3d"
    opts = TrialOptions(cut=True, rate=25)
    for files in ([named, box], [box, named]):
        _, subjects = study_problems(files, opts)
        assert len(set(subjects)) == 2 and "Daphnee" in subjects, (files, subjects)


def test_reach_command_with_auto_and_a_strategy_model(tmp_path, study, capsys):
    _, res = study
    model = tmp_path / "model.json"
    StrategyModel.from_dict(res["model"]).save(model)
    h0 = wrist_position(L, TH0)
    up = ",".join(f"{v:.3f}" for v in h0 + [0.0, 0.05, 0.3])
    out = tmp_path / "r.json"
    args = ["reach", "--target", up, "--out", str(tmp_path / "r.csv"), "--json", str(out)]
    assert main([*args, "--preset", "AUTO"]) == 0
    got = json.loads(out.read_text())
    assert got["strategy"] == "AUTO"
    assert np.allclose(got["targets"][0]["weights"], STRATEGY_PRESETS["UD"].weights)
    assert main([*args, "--strategy-model", str(model)]) == 0
    got = json.loads(out.read_text())
    want = StrategyModel.load(model).strategy(L, TH0, np.array(got["targets"][0]["target"]))
    assert np.allclose(got["targets"][0]["weights"], want.weights)
    assert main([*args, "--strategy-model", str(tmp_path / "none.json")]) == 2
    assert "no such strategy model" in capsys.readouterr().err


def test_a_strategy_model_reads_a_grip_points_reach_in_the_wrists_terms(tmp_path, capsys):
    """A strategy model learns from wrist paths (problem_features), so for a reach whose palm
    or fingertips go to the target it reads the features where the wrist starts and ends: the
    weights it gives are those of the wrist's end when the grip point arrives (to 0.01 in log
    weight), not of the grip point's target read as the wrist's (the old reading, which
    differed by up to a factor of 2.9 at the fingertips with these coefficients). The reach
    command gives the same weights; with the wrist reaching nothing changes."""
    from core.linkage import grip_linkage

    rng = np.random.default_rng(0)
    z = np.log([4.0, 1.0, 2.0, 1.0])
    model = StrategyModel(z - z.mean(), rng.normal(0, 0.6, (4, 8)), np.zeros(8), np.ones(8),
                          1.0, 12)  # fmt: skip
    targets = [(0.3, 0.45, 0.25), (0.2, 0.5, 0.6), (-0.3, 0.35, 0.3), (0.1, 0.55, 0.4)]
    old_gap = 0.0
    for grip in ("palm", "fingertips"):
        chain = grip_linkage(L, grip)
        for t in map(np.array, targets):
            s = strategy_for_reach("MODEL", chain, TH0, t, model, L)
            path = minimum_jerk_path(wrist_position(chain, TH0), t, 1.0, 25)
            end = predict(chain, TH0, path, s.weights, closed_loop=True).theta[-1]
            at_end = model.strategy(L, TH0, wrist_position(L, end)).weights
            assert np.max(np.abs(np.log(s.weights / at_end))) < 0.01, (grip, t)
            old = model.strategy(chain, TH0, t).weights
            old_gap = max(old_gap, float(np.max(np.abs(np.log(old / at_end)))))
    assert old_gap > 0.5
    same = strategy_for_reach("MODEL", L, TH0, np.array(targets[0]), model, L)
    assert np.array_equal(same.weights, model.strategy(L, TH0, np.array(targets[0])).weights)
    # the reach command at the fingertips
    model.save(tmp_path / "m.json")
    out = tmp_path / "r.json"
    xyz = ",".join(map(str, targets[0]))
    argv = ["reach", "--target", xyz, "--grip", "fingertips", "--strategy-model",
            str(tmp_path / "m.json"), "--out", str(tmp_path / "r.csv"), "--json", str(out)]  # fmt: skip
    assert main(argv) == 0, capsys.readouterr().err
    got = json.loads(out.read_text())["targets"][0]["weights"]
    want = strategy_for_reach("MODEL", grip_linkage(L, "fingertips"), TH0,
                              np.array(targets[0]), StrategyModel.load(tmp_path / "m.json"), L)  # fmt: skip
    assert np.allclose(got, want.weights)


def test_validate_command_on_trial_files(tmp_path, capsys):
    files = []
    for code in ("AP13", "ML34", "UD48"):
        f = tmp_path / f"s1_{code}.csv"
        assert main(["synth", str(f), "--code", code, "--seed", "1"]) == 0
        files.append(str(f))
    out, model = tmp_path / "v.json", tmp_path / "model.json"
    assert main(["validate", *files, "--json", str(out), "--jobs", "1",
                 "--model-out", str(model)]) == 0  # fmt: skip
    text = capsys.readouterr().out
    assert "held out" in text and "median" in text
    assert f"wrote {model} (the strategy model fitted on 3 of the 3 trials)" in text
    assert json.loads(model.read_text())["trials"] == 3
    got = json.loads(out.read_text())
    assert [r["trial"] for r in got["held_out"]] == ["s1_AP13", "s1_ML34", "s1_UD48"]
    assert main(["validate", files[0]]) == 2
    assert "at least 2 trials" in capsys.readouterr().err
    # by subject: labels without a "Subject:" prefix make each file its own subject
    assert main(["validate", *files, "--group-by", "subject", "--json", str(out)]) == 0
    assert [r["group"] for r in json.loads(out.read_text())["held_out"]] == [
        "s1_AP13", "s1_ML34", "s1_UD48"
    ]  # fmt: skip


@pytest.mark.skipif(not TENNIS.is_file(), reason="shared real data (../shared/data) not present")
def test_side_auto_takes_the_arm_that_moves():
    trial = read_trial(TENNIS)
    auto = prepare_trial(trial, side="auto", max_gap=30)
    assert auto.landmarks.side == "right"  # the serving arm
    assert any("side auto: the right arm" in w for w in auto.warnings)
    # the same recording with left and right swapped: now the left arm serves
    swap = {}
    for label in trial.labels:
        head, _, tail = label.partition(":")
        swap[label] = (
            f"{head}:{'L' + tail[1:] if tail[:1] == 'R' else 'R' + tail[1:] if tail[:1] == 'L' else tail}"
        )
    mirrored = replace(trial, labels=tuple(swap[x] for x in trial.labels))
    assert prepare_trial(mirrored, side="auto", max_gap=30).landmarks.side == "left"


def test_a_dask_cluster_gives_the_process_pools_numbers(tmp_path, monkeypatch):
    pytest.importorskip("distributed", reason="Dask is an optional dependency")
    from distributed import LocalCluster

    from core.batch import run_batch

    # six reaches: each study's tasks are the same whatever their number, and the whole
    # population's study on the cluster cost 42 s of the suite's 7 minutes
    probs = population(6)
    on_pool = validate(probs, jobs=2)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=":0") as cluster:  # fmt: skip
        address = cluster.scheduler_address
        local, dist = tmp_path / "local.csv", tmp_path / "dask.csv"
        run_batch(probs, out=local, jobs=2)
        run_batch(probs, out=dist, scheduler=address)
        assert local.read_bytes() == dist.read_bytes()
        on_cluster = validate(probs, jobs=1, scheduler=address)
    assert json.dumps(on_cluster, sort_keys=True) == json.dumps(on_pool, sort_keys=True)
    # nothing listens there: the client gives up after CONNECT_TIMEOUT (20 s, here 2)
    monkeypatch.setattr("core.parallel.CONNECT_TIMEOUT", "2s")
    with pytest.raises(ErgoReachError, match="cannot reach a Dask scheduler.* after 2 s"):
        run_batch(probs[:2], scheduler="tcp://127.0.0.1:9")


def test_the_model_learns_from_the_smooth_own_fits_or_from_all_if_none_is():
    from core.validate import _learnable, summarise

    assert _learnable([0, 1, 2], [True, False, False]) == [1, 2]
    assert _learnable([0, 2], [True, False, True]) == [0, 2]  # all chaotic: all of them
    # results of earlier versions, without the mark, do not claim that none was chaotic
    row = {"trial": "a", "group": "a", "c1": dict.fromkeys(METHODS, 1.0)}
    assert summarise([row])["own_chaotic"] is None
    assert summarise([{**row, "own_chaotic": False}])["own_chaotic"] == 0


def test_the_table_keeps_its_columns_aligned_past_a_marked_own_fit():
    """A chaotic own fit's ``*`` follows its number: it was put in the number's last place, so
    the marked row's digits stood one column left of the others'."""
    from core.validate import summarise, table

    rows = [{"trial": name, "group": name, "c1": dict.fromkeys(METHODS, v), "own_chaotic": chaotic}
            for name, v, chaotic in (("a", 5.23, False), ("b", 20.08, True))]  # fmt: skip
    lines = table({"held_out": rows, "summary": summarise(rows)}).splitlines()
    a, b = lines[3], lines[4]
    assert b.endswith("20.08*") and a.endswith("5.23")
    assert len(b) == len(a) + 1 and b.rindex("20.08") + 5 == len(a)
    # names shorter than the header's "held out" (they stood 3 columns left of its heads)
    head, median = lines[1], lines[6]
    assert len(a) == len(head) == len(median) and median.startswith("median ")


@pytest.mark.skipif(not (DATA / "pyomeca-irsst-boxlift").is_dir(),
                    reason="shared real data (../shared/data) not present")  # fmt: skip
def test_a_subject_is_the_prefix_of_the_labels_its_landmarks_came_from(tmp_path):
    """The box lift's labels are Daphnee:'s and the box's (boite:): two prefixes, so its
    subject was its file's name. Files without prefixes were grouped by their names, so one
    subject's reach.csv and another's reach.c3d made one group."""
    from core.validate import study_problems

    box = DATA / "pyomeca-irsst-boxlift" / "markers_analogs.c3d"
    _, subjects = study_problems([box], TrialOptions(cut=True))
    assert subjects == ["Daphnee"]
    files = []
    for seed, (folder, code) in enumerate((("ann", "AP13"), ("bob", "AP13"), ("ann", "ML34"))):
        (tmp_path / folder).mkdir(exist_ok=True)
        name = "reach.csv" if code == "AP13" else "reach2.csv"
        f = tmp_path / folder / name
        assert main(["synth", str(f), "--code", code, "--seed", str(seed + 1)]) == 0
        files.append(f)
    said: list[str] = []
    _, subjects = study_problems(files, warn=said.append, by_subject=True)
    assert subjects == ["reach", "bob/reach", "reach2"]
    assert said[1] == ("reach.csv: its landmarks' labels name no subject (SUBJECT:LABEL); it is "
                       "a subject of its own, 'bob/reach'")  # fmt: skip
    # three subjects' files of one name in folders of one name: three subjects still
    more = []
    for seed, top in enumerate(("x", "y", "z")):
        (tmp_path / top / "s1").mkdir(parents=True)
        more.append(tmp_path / top / "s1" / "reach.csv")
        assert main(["synth", str(more[-1]), "--code", "AP13", "--seed", str(seed + 10)]) == 0
    assert len(set(study_problems(more)[1])) == 3
    with pytest.raises(ErgoReachError, match="--all-segments makes each reach segment a trial, "
                       "and --segment 2 picks one: give one of them"):  # fmt: skip
        study_problems(files, TrialOptions(segment=2), all_segments=True)
