"""Named settings (``presets/*.json`` at the repository / extension root) as serialised
``ReconstructionConfig`` values: ``{"name": ..., "description": ..., "config": {...}}``
where ``config`` holds only the fields that differ from the defaults, nested per stage."""

import dataclasses
import json
from pathlib import Path

from .errors import InvalidInput

__all__ = ["PRESETS_DIR", "preset_names", "load_preset", "config_to_dict", "config_from_dict"]

PRESETS_DIR = Path(__file__).resolve().parent.parent / "presets"


def config_to_dict(config):
    """A (nested) frozen dataclass as plain JSON data."""
    out = {}
    for f in dataclasses.fields(config):
        value = getattr(config, f.name)
        out[f.name] = config_to_dict(value) if dataclasses.is_dataclass(value) else (
            list(value) if isinstance(value, tuple) else value)
    return out


def config_from_dict(cls, data, where="config"):
    """Build dataclass ``cls`` from (partial) JSON data; unknown keys are refused by name."""
    if not isinstance(data, dict):
        raise InvalidInput(f"{where} must be a JSON object, got {type(data).__name__}.")
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise InvalidInput(f"{where} has unknown settings {', '.join(unknown)}; known: "
                           f"{', '.join(fields)}.")
    kwargs = {}
    defaults = cls()
    for name, value in data.items():
        current = getattr(defaults, name)
        if dataclasses.is_dataclass(current):
            kwargs[name] = config_from_dict(type(current), value, f"{where}.{name}")
        elif isinstance(current, tuple):
            kwargs[name] = tuple(value)
        else:
            kwargs[name] = value
    return dataclasses.replace(defaults, **kwargs)


def preset_names(directory=PRESETS_DIR):
    return sorted(p.stem for p in Path(directory).glob("*.json"))


def load_preset(name, directory=PRESETS_DIR):
    """(ReconstructionConfig, description) of the preset ``name`` (file stem, any case)."""
    from .pipeline import ReconstructionConfig
    path = Path(directory) / f"{name.lower()}.json"
    if not path.is_file():
        raise InvalidInput(f"There is no preset {name!r}; choose one of "
                           f"{', '.join(preset_names(directory))}.")
    data = json.loads(path.read_text())
    return (config_from_dict(ReconstructionConfig, data.get("config", {}), f"preset {name}"),
            data.get("description", ""))
