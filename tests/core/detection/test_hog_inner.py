"""The HOG boxes' inner search (core.detection.hog_proposals.HogScanner.inner_search,
HOG_INNER): off by default; on, it finds a face sitting in the lower part of a box too large
for it, and it only ever raises a box's decision."""

import numpy as np
import pytest

from conftest import SMOKE
from core.detection import hog_proposals
from core.detection.detection import DetectionConfig, load_detector
from core.detection.proposals import Pyramid
from core.detection.scoring import WINDOW
from core.io.images import read_image
from core.io.imageops import to_grey

CONFIG = DetectionConfig(proposals="hog", roll_angles=(), mirror=False)
GRID = hog_proposals.INNER_GRID


@pytest.fixture(scope="module")
def face():
    det = load_detector()
    if det.hog_rule_ is None:
        pytest.skip("the shipped detector has no HOG stage")
    grey = to_grey(read_image(SMOKE / "eos_lfpw" / "image_0010.png"))
    best = det.detect(grey, CONFIG)[0]
    # The scan window of the reported box (box_rule: 1.4 times the window, 0.1 side lower).
    x, y, side, _ = best.box
    dx, dy, k = det.box_rule_
    ws = side / k
    cx, cy = x + side / 2 - dx * ws, y + side / 2 - dy * ws
    return det, grey, (cx, cy, ws), best


def test_off_by_default_and_never_called(face, monkeypatch):
    det, grey, _, _ = face
    assert hog_proposals.HOG_INNER is None
    monkeypatch.setattr(det, "inner_search", lambda *a: pytest.fail("inner search ran"))
    assert det.hog_scored(grey, CONFIG)


def test_finds_a_face_low_in_a_box_too_large_for_it(face, monkeypatch):
    """A box 1/0.6 times the face's window, the face 0.3 box sides below its centre and 0.05
    to the right (a head seen from above: hair fills the box): the rule's window misses it,
    the inner search comes within two window px and one scale step of the face's window."""
    det, grey, (cx, cy, ws), best = face
    side = ws / 0.6
    rect = np.array([cx - 0.05 * side - side / 2, cy - 0.3 * side - side / 2, side, side])
    pyramid = Pyramid(grey)
    monkeypatch.setattr(hog_proposals, "HOG_INNER", GRID)
    (x0, y0, S), d = det.inner_search(pyramid, rect)
    assert d > 0
    S0 = ws / WINDOW
    assert abs(x0 + WINDOW * S / 2 - cx) < 2 * S0 and abs(y0 + WINDOW * S / 2 - cy) < 2 * S0
    assert abs(np.log(S / S0)) < np.log(1.1) * 1.01
    # Only offsets that do not reach the face's place: nothing near as good.
    monkeypatch.setattr(hog_proposals, "HOG_INNER", ((0.55, 0.7), (-0.25,), (-0.25,)))
    far = det.inner_search(pyramid, rect)
    assert far is None or far[1] < d - 0.5


def test_it_only_raises_a_boxs_decision(face, monkeypatch):
    """With the inner search on, every box scored without it keeps a decision at least as
    high (boxes none of whose own windows passed may come in), the face stays found."""
    det, grey, _, best = face
    monkeypatch.setattr(hog_proposals, "_outside_better", lambda scored: scored)
    monkeypatch.setattr(hog_proposals, "INNER_BELOW", 10.0)      # every box searched
    plain = det.hog_scored(grey, CONFIG)
    monkeypatch.setattr(hog_proposals, "HOG_INNER", GRID)
    inner = det.hog_scored(grey, CONFIG)
    by_response = {round(r, 6): d for _, d, _, r, _ in inner}
    assert len(inner) >= len(plain)
    for _, d, _, r, _ in plain:
        assert by_response[round(r, 6)] >= d
    assert max(p for *_, p in inner) >= best.score - 1e-9
