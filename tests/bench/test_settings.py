"""bench/settings.py: the benches' NAME=VALUE options."""

import sys

from conftest import ROOT

sys.path.insert(0, str(ROOT / "bench"))
from settings import literals  # noqa: E402


def test_literals_read_python_values_and_keep_bare_words():
    got = literals(["outline_turn=(20.0, 5.0)", "outline_turn_points=all", "eta=0.18",
                    "enabled=True", "blur_cm=(0.1,0.05)", "eta=0.36"])
    assert got == {"outline_turn": (20.0, 5.0), "outline_turn_points": "all", "eta": 0.36,
                   "enabled": True, "blur_cm": (0.1, 0.05)}
    assert isinstance(got["outline_turn"], tuple) and got["enabled"] is True
    assert literals([]) == {}
