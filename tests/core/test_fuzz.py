"""Damaged files: every corrupted variant of the real files gives a clear error, never a
traceback of another kind and never a hang."""

import numpy as np
import pytest

from core import ErgoReachError
from core.trials import prepare_trial

pytestmark = pytest.mark.timeout(240)

SOURCES = [
    "pyomeca-irsst-boxlift/markers_analogs.c3d",
    "kineticstoolkit/kinematics_tennis_serve.c3d",
    "c3d-org-samples/Sample02/dec_int.c3d",
    "c3d-org-samples/Sample02/sgi_real.c3d",
    "pyomeca-irsst-boxlift/markers.csv",
    "pyomeca-irsst-boxlift/markers.trc",
]


def variants(raw: bytes, rng: np.random.Generator):
    n = len(raw)
    for frac in (0.0, 0.001, 0.01, 0.05, 0.2, 0.5, 0.9, 0.999):
        yield f"truncated at {frac:.1%}", raw[: int(n * frac)]
    for k in range(12):
        b = bytearray(raw)
        # damage the header and parameter section, where the damage is most dangerous
        hot = min(n, 4096) if k % 2 else n
        for pos in rng.integers(0, hot, size=int(rng.integers(1, 40))):
            b[pos] = int(rng.integers(0, 256))
        yield f"bytes flipped #{k}", bytes(b)
    yield "random bytes", rng.integers(0, 256, size=min(n, 20000), dtype=np.uint8).tobytes()
    yield "zeros", bytes(min(n, 5000))
    yield "text in a binary", b"hello,world\n" * 50


def test_corrupted_real_files_fail_cleanly(shared_data, tmp_path):
    rng = np.random.default_rng(2026)
    outcomes = {"ok": 0, "error": 0}
    for src in SOURCES:
        raw = (shared_data / src).read_bytes()
        ext = src.rsplit(".", 1)[1]
        for i, (what, data) in enumerate(variants(raw, rng)):
            path = tmp_path / f"v{i}.{ext}"
            path.write_bytes(data)
            try:
                prepare_trial(path, max_gap=1000, cut=True)
                outcomes["ok"] += 1
            except ErgoReachError as exc:
                msg = str(exc)
                assert msg and "\n" not in msg.strip(), (src, what, msg)
                outcomes["error"] += 1
            # anything else propagates and fails the test, naming the variant
    assert outcomes["error"] > 40


def test_wrong_content_for_the_extension(shared_data, tmp_path):
    raw = (shared_data / "pyomeca-irsst-boxlift" / "markers_analogs.c3d").read_bytes()
    for ext in ("csv", "trc", "mvnx"):
        p = tmp_path / f"binary.{ext}"
        p.write_bytes(raw[:20000])
        with pytest.raises(ErgoReachError):
            prepare_trial(p)
    p = tmp_path / "text.c3d"
    p.write_text((shared_data / "pyomeca-irsst-boxlift" / "markers.csv").read_text()[:5000])
    with pytest.raises(ErgoReachError, match="C3D"):
        prepare_trial(p)
