"""The detection tests' shipped detector, for the tests of its HOG stage."""

import pytest


@pytest.fixture(scope="module")
def det():
    """The shipped detector (``core.detection.detection.load_detector``); the test is skipped
    where the file has no HOG stage."""
    from core.detection.detection import load_detector
    d = load_detector()
    if d.hog_rule_ is None:
        pytest.skip("the shipped detector has no HOG stage")
    return d
