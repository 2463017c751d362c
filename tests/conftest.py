import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))   # so that tests can `from conftest import ROOT, SMOKE`
SHARED = ROOT.parent / "shared"
DATA = SHARED / "data"
SMOKE = DATA / "smoke"


@pytest.fixture(scope="session")
def model():
    from core.model.morphable_model import load_model
    return load_model()


@pytest.fixture
def rng():
    return np.random.default_rng(0)
