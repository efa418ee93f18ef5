"""Defects a failure search found in the trial readers: bad frame numbers, a Vicon export with
its Devices section first, labels of several subjects (or twice), and the rate of rounded
times."""

from pathlib import Path

import numpy as np
import pytest

from core import MarkerError, TrialFormatError
from core.cli import main
from core.landmark_csv import write_landmark_csv
from core.presets import resolve_landmarks
from core.readers import read_trial

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE_CSV = ROOT / "assets" / "example_reach.csv"
SIX = ("R_ASIS", "L_ASIS", "SUPRASTERNALE", "R_ACROMION", "R_ELBOW", "R_WRIST")


def example():
    """The example reach: times (T,) s and the six landmarks {name: (T, 3)} m."""
    t = read_trial(EXAMPLE_CSV)
    return t.metadata["times"], {lab: t.marker(lab) for lab in t.labels}


# --- 1. a frame number that is not a number ---------------------------------------------------


@pytest.mark.parametrize("frame", ["1a", "1e400", "nan", "-inf"])
def test_a_trc_frame_number_that_is_not_a_number_names_the_line(shared_data, tmp_path, frame):
    """The first frame number of the shared TRC (file line 7, after the blank line 6) made
    a ValueError or OverflowError traceback."""
    lines = (shared_data / "pyomeca-irsst-boxlift" / "markers.trc").read_text().splitlines()
    cells = lines[6].split(",")
    assert cells[0] == "1"
    lines[6] = ",".join([frame] + cells[1:])
    bad = tmp_path / "bad.trc"
    bad.write_text("\n".join(lines) + "\n")
    with pytest.raises(
        TrialFormatError, match=rf"bad\.trc: line 7: the frame number '{frame}' is not a whole"
    ):
        read_trial(bad)


@pytest.mark.parametrize("frame", ["x", "inf"])
def test_a_vicon_frame_number_that_is_not_a_number_names_the_line(
    shared_data, tmp_path, capsys, frame
):
    lines = (shared_data / "pyomeca-irsst-boxlift" / "markers.csv").read_text().splitlines()
    cells = lines[5].split(",")
    assert lines[0].startswith("Trajectories") and cells[0] == "1"
    lines[5] = ",".join([frame] + cells[1:])
    bad = tmp_path / "bad.csv"
    bad.write_text("\n".join(lines) + "\n")
    with pytest.raises(TrialFormatError, match=f"line 6: the frame number '{frame}' is not a"):
        read_trial(bad)
    # The command line says it in one line, with exit status 2.
    assert main(["info", str(bad)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("error: bad.csv: line 6: the frame number")


# --- 2. a Vicon export whose Trajectories come after the Devices ------------------------------


def devices_section(frames: int, per_frame: int = 20) -> str:
    """A Nexus Devices section (two EMG channels at 20 samples a frame) and its blank line."""
    rows = ["Devices", str(100 * per_frame), ",,EMG - Voltage,", "Frame,Sub Frame,EMG1,EMG2"]
    rows.append(",,V,V")
    rows += [f"{f},{s},0.001,-0.002" for f in range(1, frames + 1) for s in range(per_frame)]
    return "\n".join(rows) + "\n\n"


def test_vicon_trajectories_after_a_long_devices_section(shared_data, tmp_path):
    """The shared Vicon CSV with 11 600 lines (200 kB) of analog data before it was taken for a
    landmark CSV ("the first column must be 'time'")."""
    source = shared_data / "pyomeca-irsst-boxlift" / "markers.csv"
    want = read_trial(source)
    devices = devices_section(580)
    assert devices.count("\n") > 10_000 and len(devices) > 1 << 16
    path = tmp_path / "devices.csv"
    path.write_text(devices + source.read_text())
    got = read_trial(path)
    assert got.format == "Vicon CSV" and got.labels == want.labels
    assert got.rate == want.rate == 100.0 and got.first_frame == want.first_frame == 1
    np.testing.assert_array_equal(got.positions, want.positions)
    # Errors name the file's own lines, counted from its start.
    lines = path.read_text().splitlines()
    at = devices.count("\n") + 6  # the first frame of the Trajectories section, 1-based
    cells = lines[at - 1].split(",")
    assert cells[0] == "1"
    cells[4] = "abc"
    lines[at - 1] = ",".join(cells)
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(TrialFormatError, match=f"line {at}: 'abc' is not a number"):
        read_trial(path)
    # Analog data and no Trajectories section: still not a trial.
    only = tmp_path / "only_devices.csv"
    only.write_text(devices_section(10))
    with pytest.raises(TrialFormatError):
        read_trial(only)


# --- 3. labels of several subjects, and a label twice -----------------------------------------


def two_subjects(tmp_path) -> tuple[Path, dict, dict]:
    """A landmark CSV with Ann's six landmarks and Bob's (Bob 1 m along +x)."""
    times, marks = example()
    ann = {f"Ann:{k}": v for k, v in marks.items()}
    bob = {f"Bob:{k}": v + [1.0, 0.0, 0.0] for k, v in marks.items()}
    path = tmp_path / "two.csv"
    write_landmark_csv(path, times, {**ann, **bob})
    return path, ann, bob


def test_two_subjects_are_refused_until_the_map_chooses(tmp_path):
    """Ann's landmarks were taken, silently, even when --map named Bob's wrist."""
    path, _, bob = two_subjects(tmp_path)
    trial = read_trial(path)
    with pytest.raises(MarkerError) as info:
        resolve_landmarks(trial)
    msg = str(info.value)
    assert "R_WRIST: Ann:R_WRIST or Bob:R_WRIST" in msg and "--map R_ASIS=Ann:R_ASIS," in msg
    # Bob's wrist chosen, the rest still open: the suggestion takes Bob for them too.
    with pytest.raises(MarkerError) as info:
        resolve_landmarks(trial, mapping="R_WRIST=Bob:R_WRIST")
    msg = str(info.value)
    assert "R_ELBOW: Ann:R_ELBOW or Bob:R_ELBOW" in msg and "R_WRIST:" not in msg
    assert "--map R_ASIS=Bob:R_ASIS," in msg and "R_ELBOW=Bob:R_ELBOW" in msg
    # A whole label matches exactly (in any case) and nothing else.
    lm = resolve_landmarks(trial, mapping=",".join(f"{k}=bob:{k.lower()}" for k in SIX))
    assert lm.preset == "user" and lm.sources["R_WRIST"] == "Bob:R_WRIST"
    for k in SIX:
        np.testing.assert_allclose(lm.positions[k], bob[f"Bob:{k}"], atol=1e-6)  # to the µm
    with pytest.raises(MarkerError, match=r"R_WRIST \(label Cy:R_WRIST\)"):
        resolve_landmarks(
            trial, mapping=",".join(f"{k}=Bob:{k}" for k in SIX[:5]) + ",R_WRIST=Cy:R_WRIST"
        )


def test_a_prefixed_map_label_selects_that_subject_only(shared_data):
    """One subject and a box (the shared files' ``Daphnee:`` and ``boite:``) still match without
    prefixes; a prefixed label names that subject's marker, and another subject's none."""
    tennis = read_trial(shared_data / "kineticstoolkit" / "kinematics_tennis_serve.c3d")
    lm = resolve_landmarks(tennis, mapping="R_WRIST=Derrick:RWRA+Derrick:RWRB")
    assert lm.sources["R_WRIST"] == "Derrick:RWRA + Derrick:RWRB"
    with pytest.raises(MarkerError, match=r"R_WRIST \(label Other:RWRA\+Other:RWRB\)"):
        resolve_landmarks(tennis, mapping="R_WRIST=Other:RWRA+Other:RWRB")
    box = read_trial(shared_data / "pyomeca-irsst-boxlift" / "markers_analogs.c3d")
    assert any(lab.startswith("boite:") for lab in box.labels)
    lm = resolve_landmarks(box)
    assert lm.preset == "isb" and lm.sources["R_WRIST"] == "Daphnee:STYLr + Daphnee:STYLu"


def test_a_c3d_label_twice_is_refused(shared_data, tmp_path):
    """The shared C3D with its LARM_elb marker renamed ACRO_tip: the first of the two made the
    acromion, silently."""
    data = (shared_data / "pyomeca-irsst-boxlift" / "markers_analogs.c3d").read_bytes()
    assert data.count(b"Daphnee:LARM_elb") == 1
    path = tmp_path / "twice.c3d"
    path.write_bytes(data.replace(b"Daphnee:LARM_elb", b"Daphnee:ACRO_tip"))
    trial = read_trial(path)
    assert trial.labels.count("Daphnee:ACRO_tip") == 2
    with pytest.raises(MarkerError) as info:
        resolve_landmarks(trial)
    msg = str(info.value)
    assert "R_ACROMION: Daphnee:ACRO_tip or Daphnee:ACRO_tip" in msg
    assert "Daphnee:ACRO_tip more than once: rename the markers" in msg
    with pytest.raises(MarkerError, match="more than once"):
        resolve_landmarks(trial, mapping="R_ACROMION=Daphnee:ACRO_tip")
    # Mapped to another marker, the trial reads.
    lm = resolve_landmarks(trial, mapping="R_ACROMION=CLAV_AC")
    assert lm.sources["R_ACROMION"] == "Daphnee:CLAV_AC"


# --- 4. the rate of rounded times -------------------------------------------------------------


def test_the_rate_of_times_rounded_to_the_millisecond(tmp_path):
    """120 Hz written to the ms (steps of 8 and 9 ms) read as 125 Hz, with a warning."""
    _, marks = example()
    n = len(next(iter(marks.values())))
    for rate, decimals in [(120, 3), (120, 4), (250, 3), (29.97, 4), (100, 2)]:
        path = tmp_path / f"r{rate}_{decimals}.csv"
        write_landmark_csv(path, np.arange(n) / rate, marks)
        lines = path.read_text().splitlines()
        for i, t in enumerate(np.arange(n) / rate, start=1):
            lines[i] = f"{t:.{decimals}f}," + lines[i].split(",", 1)[1]
        path.write_text("\n".join(lines) + "\n")
        trial = read_trial(path)
        assert trial.rate == rate and not trial.warnings, (rate, decimals, trial.rate)
    # Jitter under the rounding, and steps of 1 and 2 ms (600 Hz to the ms): each time's frame
    # number, then the least-squares step (the two end times gave 249 Hz for the first)
    from core.readers import _rate_from_times

    rng = np.random.default_rng(0)
    jittery = np.round(np.arange(100) / 250 + rng.uniform(-4e-4, 4e-4, 100), 3)
    assert _rate_from_times(jittery) == (250.0, [])
    assert _rate_from_times(np.round(np.arange(200) / 600, 3)) == (600.0, [])
    # a dropped frame in rounded times: the others' rate, and a warning that says so
    dropped = np.round(np.r_[np.arange(10), np.arange(11, 30)] / 120, 3)
    rate, warns = _rate_from_times(dropped)
    assert rate == 120.0 and "1 frame(s) are missing" in warns[0]
    # A dropped frame is not rounding: the median step's rate, and a warning.
    drop = tmp_path / "drop.csv"
    times = np.r_[np.arange(10), np.arange(11, n + 1)] / 100.0
    write_landmark_csv(drop, times, marks)
    trial = read_trial(drop)
    assert trial.rate == pytest.approx(100.0)
    assert any("not evenly spaced" in w for w in trial.warnings)


@pytest.mark.parametrize("rate", [3000, 7000, 29.97])
def test_synth_csv_reads_back_its_rate_and_times(tmp_path, capsys, rate):
    """``synth --rate 3000`` read back as 3003 Hz, 7000 as 6993.01 (times written to the µs)."""
    out = tmp_path / f"s{rate}.csv"
    assert main(["synth", "--rate", str(rate), "--duration", "0.5", str(out)]) == 0
    trial = read_trial(out)
    assert trial.rate == rate
    np.testing.assert_array_equal(trial.metadata["times"], np.arange(trial.frames) / rate)
    assert main(["info", str(out)]) == 0
    assert f"rate      {rate:g} Hz" in capsys.readouterr().out


def test_a_prefixed_label_is_compared_without_the_spaces_around_its_colon(tmp_path):
    """Bare labels were matched stripped, prefixed ones as written: ``D: R_WRIST`` in a file
    never matched ``--map R_WRIST=D:R_WRIST``."""
    from core.writers import write_c3d

    times, marks = example()
    path = tmp_path / "spaced.c3d"
    write_c3d(path, 25.0, {f"D: {name}": v for name, v in marks.items()})
    trial = read_trial(path)
    mapping = ",".join(f"{name}=D:{name}" for name in SIX)
    got = resolve_landmarks(trial, "auto", mapping)
    assert got.sources["R_WRIST"] == "D: R_WRIST"
