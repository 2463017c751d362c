import pytest

from core.errors import InvalidInput
from core.pipeline import ReconstructionConfig
from core.presets import config_from_dict, config_to_dict, load_preset, preset_names


def test_presets_load():
    assert {"fast", "balanced", "quality"} <= set(preset_names())
    fast, _ = load_preset("Fast")
    assert fast.texture.size == 512 and fast.fit.eta == ReconstructionConfig().fit.eta
    assert load_preset("balanced")[0] == ReconstructionConfig()


def test_round_trip_and_unknown_keys():
    cfg = ReconstructionConfig()
    assert config_from_dict(ReconstructionConfig, config_to_dict(cfg)) == cfg
    with pytest.raises(InvalidInput, match="textur"):
        config_from_dict(ReconstructionConfig, {"textur": {}})
    with pytest.raises(InvalidInput, match="no preset"):
        load_preset("ultra")
