import pytest

from core.errors import InvalidInput
from core.pipeline import ReconstructionConfig
from core.presets import config_from_dict, config_to_dict, load_preset, preset_names


def test_presets_load():
    assert {"fast", "balanced", "quality"} <= set(preset_names())
    fast, _ = load_preset("Fast")
    assert fast.texture.size < ReconstructionConfig().texture.size
    assert fast.fit.eta == ReconstructionConfig().fit.eta
    assert load_preset("balanced")[0] == ReconstructionConfig()


def test_round_trip_and_unknown_keys():
    cfg = ReconstructionConfig()
    assert config_from_dict(ReconstructionConfig, config_to_dict(cfg)) == cfg
    with pytest.raises(InvalidInput, match="textur"):
        config_from_dict(ReconstructionConfig, {"textur": {}})
    with pytest.raises(InvalidInput, match="no preset"):
        load_preset("ultra")


def test_a_preset_changes_a_stage_over_the_configs_own_default():
    """A preset's ``fit`` keys change the reconstruction's inner-point fit (eta 0.36, the
    expressions), not the bare LandmarkFitConfig: one source for each setting."""
    from core.pipeline import INNER_FIT
    fast, _ = load_preset("fast")
    assert fast.fit.passes == 4 and fast.named_fit.passes == 4
    assert fast.fit.eta == INNER_FIT.eta and fast.fit.expressions == INNER_FIT.expressions
    eta = config_from_dict(ReconstructionConfig, {"fit": {"eta": 0.2}})
    assert eta.fit.eta == 0.2 and eta.fit.expressions == INNER_FIT.expressions


def test_user_config_is_the_one_way_from_choices_to_a_config():
    from core.presets import user_config
    assert user_config() == ReconstructionConfig()
    c = user_config("quality", correct_lighting=False, fit_expression=False, face=2, frame=7,
                    model_path="/m/ict.npz")
    quality, _ = load_preset("quality")
    assert c.texture.size == quality.texture.size and c.fit.passes == quality.fit.passes
    assert c.texture.illumination.correct is False and c.fit.expressions == ()
    assert c.face == 2 and c.video.frame == 7 and c.model_path == "/m/ict.npz"
    assert c.fit.eta == quality.fit.eta
    with pytest.raises(InvalidInput, match="face"):
        user_config(face=-1)
    with pytest.raises(InvalidInput, match="frame"):
        user_config(frame=-3)


def test_reconstruction_config_validates_where_it_is_made():
    from dataclasses import replace
    with pytest.raises(InvalidInput, match="fit_points"):
        replace(ReconstructionConfig(), fit_points=("nose_tip", "mouth_left"))
    with pytest.raises(InvalidInput, match="min_face_score"):
        ReconstructionConfig(min_face_score=1.5)


def test_a_presets_outputs_are_an_output_config():
    """``outputs`` of a preset file is core.io.export.OutputConfig's, validated there; a
    preset without it writes the defaults."""
    from core.io.export import OutputConfig
    from core.presets import output_config
    assert output_config("balanced") == OutputConfig()
    assert output_config("fast").preview_size < OutputConfig().preview_size
    assert config_from_dict(OutputConfig, {"preview_size": 256}).preview_size == 256
    with pytest.raises(InvalidInput, match="preview_size"):
        OutputConfig(preview_size=40)
    with pytest.raises(InvalidInput, match="previewsize"):
        config_from_dict(OutputConfig, {"previewsize": 256})


def test_write_outputs_draws_the_preview_at_the_outputs_size(tmp_path, model):
    """The preview's tiles are OutputConfig.preview_size square (two side by side), the
    segmentation panel a third of it tall, framed in white, in the first tile's corner."""
    from conftest import SMOKE
    from core.io.export import OutputConfig, write_outputs
    from core.io.images import read_image
    from core.pipeline import reconstruct
    photo = SMOKE / "eos_lfpw" / "image_0010.png"
    result = reconstruct(photo, SMOKE / "eos_lfpw" / "image_0010.pts",
                         config=load_preset("fast")[0], model=model)
    written = write_outputs(result, tmp_path, config=OutputConfig(preview_size=256))
    preview = read_image(written["preview"])
    assert preview.shape[1] == 512 and preview.shape[0] in (256, 512)   # a second row: synthesis
    top = 256 - 256 // 3 - 4                                      # the panel's first row
    assert (preview[top - 2, 2] == 255).all() and (preview[top - 1, 2:40] == 255).all()
    assert not (preview[top + 10, 4:40] == 255).all()              # the panel inside
