"""`python -m core landmarks --json`: every nose candidate with its score."""

import json

import numpy as np
import pytest

from core.training.datasets import data_dir, smoke_faces


@pytest.mark.parametrize("measure", ["descent", "residual"])
def test_nose_candidates_are_listed_with_their_scores(tmp_path, measure):
    if not (data_dir() / "smoke").is_dir():
        pytest.skip("smoke data not available")
    from core.cli import main
    rec = next(r for r in smoke_faces() if r.source == "lfpw")
    out = tmp_path / "out.json"
    assert main(["landmarks", str(rec.image), "--json", str(out), "--nose", measure]) == 0
    face = json.loads(out.read_text())["faces"][0]
    choice = face["candidates"]["nose_choice"]
    rows = choice["candidates"]
    assert choice["measure"] == measure
    assert len(rows) == len(face["candidates"]["nose"]) + 1 and rows[-1]["descent"]
    for r in rows:
        assert {"point", "shape", "colour", "residual", "seen", "score"} <= set(r)
        assert r["shape"] >= 0 and r["colour"] >= 0 and r["seen"] > 0
    scores = [np.inf if r["score"] is None else r["score"] for r in rows]
    assert choice["chosen"] == int(np.argmin(scores))
    if measure == "descent":
        assert choice["chosen"] == len(rows) - 1
    else:
        total = [r["shape"] + r["colour"] + r["residual"] for r in rows]
        np.testing.assert_allclose(scores, total, atol=2e-3)
    np.testing.assert_allclose(face["landmarks"]["nose_tip"], rows[choice["chosen"]]["point"],
                               atol=0.01)
