import numpy as np
import pytest

from core import Linkage, protocol_paths
from core.batch import BatchItem, movement_type
from core.fit import FitResult
from core.synthetic import synthetic_reach

pytest.importorskip("matplotlib", reason="matplotlib is optional; plots are skipped without it")

from core.plots import plot_profiles, plot_shares, plot_validation

W = [2.0, 1.0, 1.0, 1.0]


def _png_is_drawn(path):
    import matplotlib.image as mpimg

    img = mpimg.imread(path)
    assert img.shape[0] > 200 and img.shape[1] > 400
    # not a blank canvas: many distinct colours (lines, bars, text)
    assert len(np.unique(img.reshape(-1, img.shape[-1]).round(2), axis=0)) > 20


def test_profile_and_share_plots(tmp_path):
    # The plots draw results; the results need not come from fits (those are tested elsewhere).
    L = Linkage.from_stature(1.7, "FEMALE")
    probs = [
        synthetic_reach(L, p.path, W, noise_deg=0.3, rng=i, name=p.code)
        for i, p in enumerate(protocol_paths(L)[::3])
    ]
    results = [FitResult.from_weights(p, W) for p in probs]
    assert results[0].criteria["C1"] == pytest.approx(probs[0].criterion("C1", W))
    _png_is_drawn(plot_profiles(probs[0], results[0], tmp_path / "profiles.png"))
    items = [BatchItem(p.name, movement_type(p.name), r) for p, r in zip(probs, results)]
    _png_is_drawn(plot_shares(items, tmp_path / "shares.png"))


def test_validation_plot(tmp_path):
    from core.validate import METHODS, summarise

    rng = np.random.default_rng(0)
    rows = [{"trial": f"t{i}", "group": f"t{i}", "frames": 25, "ridge": 1.0,
             "c1": {m: float(v) for m, v in zip(METHODS, rng.uniform(0.5, 9, len(METHODS)))}}
            for i in range(6)]  # fmt: skip
    _png_is_drawn(
        plot_validation({"held_out": rows, "summary": summarise(rows)}, tmp_path / "v.png")
    )
    # an own fit whose criterion was chaotic is a red cross, with a legend; none without
    import matplotlib.image as mpimg

    def red_pixels(path):
        img = mpimg.imread(path)
        return int(np.sum((img[..., 0] > 0.8) & (img[..., 1] < 0.2) & (img[..., 2] < 0.2)))

    assert red_pixels(tmp_path / "v.png") == 0
    rows[2]["own_chaotic"] = True
    plot_validation({"held_out": rows, "summary": summarise(rows)}, tmp_path / "marked.png")
    assert red_pixels(tmp_path / "marked.png") > 10
