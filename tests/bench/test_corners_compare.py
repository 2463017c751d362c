"""bench/corners.py --compare: the paired difference of two --save files."""

import sys

import numpy as np

from conftest import ROOT

sys.path.insert(0, str(ROOT / "bench"))
import corners  # noqa: E402

SEVEN = [36, 39, 42, 45, 48, 54, 30]


def saved(path, truth68, shift, seed):
    rng = np.random.default_rng(seed)
    est68 = truth68 + rng.normal(0, 1, truth68.shape) + shift
    n = len(truth68)
    np.savez(path, **{"smoke/truth": truth68[:, SEVEN], "smoke/truth68": truth68,
                      "smoke/zoom": np.ones(n), "smoke/descent": est68[:, SEVEN],
                      "smoke/descent68": est68,
                      "smoke/sources": np.array(["aflw2000", "dlib_examples"] * (n // 2))})


def test_paired_difference_of_a_known_offset(tmp_path, capsys):
    truth = np.random.default_rng(0).uniform(40, 160, (10, 68, 2))
    saved(tmp_path / "a.npz", truth, 0.0, 1)
    saved(tmp_path / "b.npz", truth, 3.0, 1)     # the same noise, 3 px further off in x and y
    corners.compare_saved(tmp_path / "a.npz", tmp_path / "b.npz", ["descent"])
    rows = [r for r in capsys.readouterr().out.splitlines() if r.startswith("smoke, all")]
    cells = rows[0].split("|")
    a, b, d = (float(x) for x in cells[1].split()[:3])
    assert b > a and abs(d - (b - a)) < 1e-4
    assert cells[1].split()[-1] == "0%"                      # B better on no face
    e = corners._errors(truth[:, SEVEN], truth, truth[:, SEVEN], truth)
    assert all(np.allclose(x, 0) for x in e)


def test_other_faces_are_refused(tmp_path, capsys):
    rng = np.random.default_rng(0)
    saved(tmp_path / "a.npz", rng.uniform(40, 160, (4, 68, 2)), 0.0, 1)
    saved(tmp_path / "b.npz", rng.uniform(40, 160, (4, 68, 2)), 0.0, 1)
    corners.compare_saved(tmp_path / "a.npz", tmp_path / "b.npz", ["descent"])
    assert "skipped" in capsys.readouterr().out
