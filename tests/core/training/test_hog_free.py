"""The face-free count (``core.training.hog_free.count``): crops with a box and boxes at each
threshold, from one search at the lowest."""

import numpy as np

from core.detection.detection import Detection, DetectionConfig
from core.training import hog_free


def test_the_count_takes_crops_and_boxes_at_each_threshold():
    seen = []

    class Fake:
        def detect(self, crop, config):
            seen.append(config.threshold)
            return [Detection((0.0, 0.0, 30.0, 30.0), float(p), 0.0) for p in crop.ravel()[:2]
                    if p > 0]

    crops = [(None, np.array([[0.6, 0.15]])), (None, np.array([[0.3, 0.0]])),
             (None, np.array([[0.0, 0.0]]))]
    figures, found = hog_free.count(Fake(), crops, DetectionConfig(proposals="hog"))
    assert seen == [0.1, 0.1, 0.1]
    assert figures == {"0.1": (2, 3), "0.2": (2, 2), "0.5": (1, 1)}
    assert [len(f) for f in found] == [2, 1, 0]
