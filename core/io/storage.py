"""Versioned plain-array files for trained weights (STYLE.md, habit 6).

A weights file is ``core/weights/NAME.npz`` (plain arrays, never pickles) beside
``NAME.json``: ``{"format": NAME, "format_version": int, "sha256": of the .npz,
"data": what data made it, "command": how to remake it, "metrics": {...}, ...}``.
The loader refuses an unknown version or a file whose checksum does not match, with a
message that says what to do.
"""

import hashlib
import json
import zipfile
from pathlib import Path

import numpy as np

from ..errors import InvalidModelFile, MissingModelFile, UnsupportedVersion

__all__ = ["WEIGHTS_DIR", "save_weights", "load_weights"]

WEIGHTS_DIR = Path(__file__).resolve().parent.parent / "weights"


def _sha256(path):
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def save_weights(name, arrays, meta, directory=WEIGHTS_DIR):
    """Write NAME.npz (compressed) and NAME.json; ``meta`` must hold format_version,
    data, command and metrics.  Returns the .npz path."""
    for key in ("format_version", "data", "command", "metrics"):
        if key not in meta:
            raise ValueError(f"weights metadata needs {key!r}")
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    npz = directory / f"{name}.npz"
    np.savez_compressed(npz, **{k: np.asarray(v) for k, v in arrays.items()})
    header = {"format": name, **meta, "sha256": _sha256(npz),
              "arrays": {k: [list(np.shape(v)), str(np.asarray(v).dtype)]
                         for k, v in arrays.items()}}
    (directory / f"{name}.json").write_text(json.dumps(header, indent=1) + "\n")
    return npz


def load_weights(name, supported_versions, directory=WEIGHTS_DIR, remake=""):
    """Read NAME.npz/.json; return (arrays dict, meta dict).

    ``supported_versions``: the format versions this code reads; ``remake``: the command
    that rebuilds the file, quoted in every error message.
    """
    directory = Path(directory)
    npz, js = directory / f"{name}.npz", directory / f"{name}.json"
    todo = f" Rebuild it with `{remake}`." if remake else ""
    if not npz.is_file() or not js.is_file():
        raise MissingModelFile(f"The trained weights {npz} (and its .json) are missing.{todo}")
    try:
        meta = json.loads(js.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise InvalidModelFile(f"{js} is not readable JSON ({exc}).{todo}")
    version = meta.get("format_version")
    if meta.get("format") != name or version not in supported_versions:
        raise UnsupportedVersion(
            f"{npz.name} is format {meta.get('format')!r} version {version!r}; this Likeness "
            f"reads {name!r} versions {sorted(supported_versions)}. Update the add-on, or "
            f"retrain.{todo}")
    if meta.get("sha256") != _sha256(npz):
        raise InvalidModelFile(f"{npz} does not match the checksum in {js.name}: it is "
                               f"damaged or was replaced.{todo}")
    try:
        with np.load(npz, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
    except (OSError, ValueError, zipfile.BadZipFile) as exc:
        raise InvalidModelFile(f"{npz} cannot be read ({exc}).{todo}")
    return arrays, meta
