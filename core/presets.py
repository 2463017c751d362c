"""Named settings (``presets/*.json`` at the repository / extension root) as serialised
``ReconstructionConfig`` values: ``{"name": ..., "description": ..., "config": {...},
"outputs": {...}}`` where ``config`` holds only the fields that differ from the defaults,
nested per stage, and the optional ``outputs`` those of ``core.io.export.OutputConfig``
(what the files written beside the head look like: the preview's size)."""

import dataclasses
import json
from pathlib import Path

from .errors import InvalidInput

__all__ = ["PRESETS_DIR", "preset_names", "load_preset", "output_config", "user_config",
           "add_choice_arguments", "config_to_dict", "config_from_dict"]

PRESETS_DIR = Path(__file__).resolve().parent.parent / "presets"


def config_to_dict(config):
    """A (nested) frozen dataclass as plain JSON data."""
    out = {}
    for f in dataclasses.fields(config):
        value = getattr(config, f.name)
        out[f.name] = config_to_dict(value) if dataclasses.is_dataclass(value) else (
            list(value) if isinstance(value, tuple) else value)
    return out


def config_from_dict(cls, data, where="config", base=None):
    """Build dataclass ``cls`` from (partial) JSON data over ``base`` (default ``cls()``):
    a nested stage's keys change that stage's default in ``base`` (not its class's bare
    default); unknown keys are refused by name."""
    if not isinstance(data, dict):
        raise InvalidInput(f"{where} must be a JSON object, got {type(data).__name__}.")
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise InvalidInput(f"{where} has unknown settings {', '.join(unknown)}; known: "
                           f"{', '.join(fields)}.")
    kwargs = {}
    defaults = cls() if base is None else base
    for name, value in data.items():
        current = getattr(defaults, name)
        if dataclasses.is_dataclass(current):
            kwargs[name] = config_from_dict(type(current), value, f"{where}.{name}", current)
        elif isinstance(current, tuple):
            kwargs[name] = tuple(value)
        else:
            kwargs[name] = value
    return dataclasses.replace(defaults, **kwargs)


def preset_names(directory=PRESETS_DIR):
    return sorted(p.stem for p in Path(directory).glob("*.json"))


def _preset_data(name, directory):
    path = Path(directory) / f"{name.lower()}.json"
    if not path.is_file():
        raise InvalidInput(f"There is no preset {name!r}; choose one of "
                           f"{', '.join(preset_names(directory))}.")
    return json.loads(path.read_text())


def load_preset(name, directory=PRESETS_DIR):
    """(ReconstructionConfig, description) of the preset ``name`` (file stem, any case)."""
    from .pipeline import ReconstructionConfig
    data = _preset_data(name, directory)
    return (config_from_dict(ReconstructionConfig, data.get("config", {}), f"preset {name}"),
            data.get("description", ""))


def output_config(name="balanced", directory=PRESETS_DIR):
    """The ``core.io.export.OutputConfig`` of the preset ``name`` (its ``outputs``; the
    defaults where it has none)."""
    from .io.export import OutputConfig
    return config_from_dict(OutputConfig, _preset_data(name, directory).get("outputs", {}),
                            f"preset {name} outputs")


def add_choice_arguments(parser):
    """The user's choices that every command line shares (``user_config``'s preset,
    correct_lighting and fit_expression), as argparse flags: --preset, --keep-lighting,
    --neutral."""
    parser.add_argument("--preset", default="balanced",
                        help=f"{', '.join(preset_names())} (presets/*.json; default balanced)")
    parser.add_argument("--keep-lighting", action="store_true",
                        help="leave the photo's light and shadow in the texture (default: "
                             "divided out, core.texture.illumination)")
    parser.add_argument("--neutral", action="store_true",
                        help="fit no expression: the face alone explains the points (default: "
                             "the photo's expression is fitted, result.json and the shape "
                             "keys hold it)")


def user_config(preset="balanced", *, correct_lighting=True, fit_expression=True, face=0,
                frame=None, model_path=None, directory=PRESETS_DIR):
    """The ReconstructionConfig of a user's choices, for every front end (``python -m core``,
    the Blender panel, the batch script): the preset's settings, then

    correct_lighting: divide the photo's light out of the texture
    (``texture.illumination.correct``); fit_expression: fit the photo's expression with the
    face (False: ``fit.expressions`` empty, a neutral face); face: which face of a photo by
    confidence rank (``face``); frame: a video's frame to use (``video.frame``; None: the
    clip is searched); model_path: an explicit model .npz (None: found as
    ``core.model.morphable_model.resolve_model_path`` says).  Validated as the config is made.
    """
    config, _ = load_preset(preset, directory)
    replace = dataclasses.replace
    texture = replace(config.texture, illumination=replace(config.texture.illumination,
                                                           correct=bool(correct_lighting)))
    fit = config.fit if fit_expression else replace(config.fit, expressions=())
    video = replace(config.video, frame=None if frame is None else int(frame))
    return replace(config, texture=texture, fit=fit, video=video, face=int(face),
                   model_path=None if model_path is None else str(model_path))
