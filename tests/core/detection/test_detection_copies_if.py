"""``DetectionConfig.copies_if`` (an option, off): the mirror image and the turned copies are
searched only where the image as it is holds a proposal scored at least that probable.  Off,
the copies are searched as before; on, a stub image search without such a proposal skips
them and one with it searches them (the HOG stage's scored rows before the threshold, the
other stages' faces at the lower threshold); the field's validation; the HOG stage's faces
with the option are the faces without it."""

from dataclasses import replace

import numpy as np
import pytest

from core.detection import hog_proposals
from core.detection.detection import Detection, DetectionConfig
from core.errors import InvalidInput

#: the HOG path with its copies, without a second look (the copies' rule alone)
HOG = DetectionConfig(proposals="hog", second_look_after=("haar",))


def _row(p, x=40.0):
    """A scored HOG row (box, decision, count, response, probability)."""
    return (np.array([x, 30.0, 60.0, 60.0]), 0.5, 3.0, 0.6, p)


@pytest.fixture
def calls(det, monkeypatch):
    """The searches of the copies made (their configs); the context stage off."""
    made = []
    monkeypatch.setattr(type(det), "_search_copies",
                        lambda self, g, c, f: made.append(c) or [])
    monkeypatch.setattr(hog_proposals, "HOG_CONTEXT", None)
    return made


def _stub_rows(det, monkeypatch, ps):
    rows = [_row(p, 40.0 + 100 * i) for i, p in enumerate(ps)]
    monkeypatch.setattr(type(det), "hog_scored", lambda self, g, c, pyr=None: list(rows))
    monkeypatch.setattr(type(det), "hog_scored_top",
                        lambda self, g, c, pyr=None: (list(rows), max(ps, default=0.0)))


GREY = np.full((240, 320), 0.5, np.float32)


def test_off_the_copies_are_searched_as_before(det, monkeypatch, calls):
    # a stub image search of no face: the copies are searched (no face of copies_below)
    monkeypatch.setattr(type(det), "_search", lambda self, g, c, f: [])
    monkeypatch.setattr(type(det), "_search_scored",
                        lambda self, g, c, f: pytest.fail("the scored search ran"))
    assert det.detect(GREY, HOG) == []
    assert len(calls) == 1
    # a face of copies_below: not
    face = Detection((40.0, 30.0, 60.0, 60.0), 0.95, 2.0, None, 5)
    monkeypatch.setattr(type(det), "_search", lambda self, g, c, f: [face])
    assert det.detect(GREY, HOG) == [face]
    assert len(calls) == 1


def test_on_the_copies_only_where_the_image_holds_a_weak_proposal(det, monkeypatch, calls):
    _stub_rows(det, monkeypatch, [0.03, 0.01])
    assert det.detect(GREY, replace(HOG, copies_if=0.05)) == []
    assert calls == []
    assert det.detect(GREY, replace(HOG, copies_if=0.02)) == []
    assert len(calls) == 1
    assert det.detect(GREY, HOG) == []          # off: searched whatever the rows
    assert len(calls) == 2
    _stub_rows(det, monkeypatch, [])
    assert det.detect(GREY, replace(HOG, copies_if=0.02)) == []
    assert len(calls) == 2
    # a face under copies_below is such a proposal; one of copies_below still spares them
    _stub_rows(det, monkeypatch, [0.5])
    found = det.detect(GREY, replace(HOG, copies_if=0.05))
    assert [d.score for d in found] == [0.5] and len(calls) == 3
    _stub_rows(det, monkeypatch, [0.95])
    assert [d.score for d in det.detect(GREY, replace(HOG, copies_if=0.05))] == [0.95]
    assert len(calls) == 3


def test_the_other_stages_look_at_their_faces_at_the_lower_threshold(det, monkeypatch, calls):
    weak = Detection((40.0, 30.0, 60.0, 60.0), 0.07, -0.5, None, 2)
    monkeypatch.setattr(type(det), "_search",
                        lambda self, g, c, f: [d for d in [weak] if d.score >= c.threshold])
    cascade = DetectionConfig(proposals="cascade")
    assert det.detect(GREY, replace(cascade, copies_if=0.08)) == [] and calls == []
    assert det.detect(GREY, replace(cascade, copies_if=0.05)) == [] and len(calls) == 1
    # the faces returned are those of the threshold itself
    strong = replace(weak, score=0.4)
    monkeypatch.setattr(type(det), "_search", lambda self, g, c, f: [
        d for d in [strong, weak] if d.score >= c.threshold])
    assert det._search_scored(GREY, replace(cascade, copies_if=0.05), None) == ([strong], 0.4)
    assert det._search_scored(GREY, replace(cascade, copies_if=0.5), None) == ([strong], 0.4)


def test_the_hog_stage_s_faces_are_those_without_the_option(det):
    rng = np.random.default_rng(3)
    grey = np.clip(0.5 + 0.25 * rng.standard_normal((180, 240)), 0, 1).astype(np.float32)
    image_only = replace(HOG, roll_angles=(), mirror=False)
    rows, top = det.hog_scored_top(grey, image_only)
    assert [r[-1] for r in rows] == [r[-1] for r in det.hog_scored(grey, image_only)]
    assert top >= max((r[-1] for r in rows), default=0.0)
    faces, _ = det._search_scored(grey, replace(image_only, copies_if=0.05), None)
    assert faces == det._search(grey, image_only, None)


@pytest.mark.parametrize("value", [0.0, -0.1, 1.5])
def test_copies_if_is_none_or_a_probability(value):
    with pytest.raises(InvalidInput):
        DetectionConfig(copies_if=value)


def test_copies_if_is_off_by_default():
    assert DetectionConfig().copies_if is None
    assert DetectionConfig(copies_if=1.0).copies_if == 1.0
