"""tools/shift_weighted_val.py: the density-ratio weights against a hand-computed case and the observed speed."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tools"))
import shift_weighted_val as swv


def test_density_ratio_of_two_bins_by_hand():
    # val: 3 slow (0.5 m/s) and 1 fast (2 m/s); shift: 1 slow, 3 fast. Two quantile bins split slow from fast:
    # p_val = (3/4, 1/4), p_shift = (1/4, 3/4) -> weights 1/3 (slow) and 3 (fast), already of mean 1 over val.
    val = np.array([0.5, 0.5, 0.5, 2.0])
    shift = np.array([0.5, 2.0, 2.0, 2.0])
    w = swv.density_ratio(val, shift, bins=2, cap=20.0)
    np.testing.assert_allclose(w, [1 / 3, 1 / 3, 1 / 3, 3.0])
    # importance weighting: the weighted val mean of a per-bin quantity is its mean under the shift distribution
    np.testing.assert_allclose(np.average(val, weights=w), shift.mean())


def test_density_ratio_cap_and_identity():
    rng = np.random.default_rng(0)
    v = rng.lognormal(size=500)
    np.testing.assert_allclose(swv.density_ratio(v, v, bins=8, cap=20.0), 1.0)      # same distribution -> 1
    w = swv.density_ratio(np.r_[np.full(99, 0.5), 2.0], np.r_[0.5, np.full(99, 2.0)], bins=2, cap=5.0)
    assert w[-1] / w[0] == pytest.approx(5.0 * 99)                                             # fast capped at 5


def test_mean_speed_of_hand_made_walkers(tmp_path):
    from typer.testing import CliRunner

    from amdcli.cli import app
    rows = [(10 * i, p, round(v * 0.4 * i, 6), float(p)) for i in range(20) for p, v in ((1, 1.0), (2, 2.0))]
    for subset in ("train", "val", "test"):                # ped 1 walks at 1 m/s, ped 2 at 2 m/s (dt 0.4 s)
        f = tmp_path / "raw" / "s" / subset / "scene.txt"
        f.parent.mkdir(parents=True)
        f.write_text("".join("\t".join(map(str, r)) + "\n" for r in rows))
    res = CliRunner().invoke(app, ["preprocess", "eth-ucy", str(tmp_path / "raw"), "--out", str(tmp_path / "out")])
    assert res.exit_code == 0, res.output
    ids, speed = swv.mean_speed(tmp_path / "out" / "s" / "test")
    assert len(ids) == 2
    np.testing.assert_allclose(speed, [1.0 if i.endswith("/1") else 2.0 for i in ids], rtol=1e-5)
