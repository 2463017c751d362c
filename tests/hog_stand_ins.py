"""Stand-ins shared by the HOG path's Platt tests (test_hog_rescore.py, test_hog_split.py)."""


class StandInRows:
    """A stand-in detector with no re-scorer: ``hog_candidates`` gives every scored proposal,
    ``hog_scored`` those the inside rule keeps (here: the first two)."""
    hog_rescore_ = None

    def __init__(self, rows):
        self.rows = rows

    def hog_candidates(self, grey, config):
        return [(*r, 0.0) for r in self.rows]

    def hog_scored(self, grey, config):
        return [(*r, 0.5) for r in self.rows[:2]]
