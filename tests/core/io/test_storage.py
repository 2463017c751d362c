"""Versioned weights files (core.io.storage): a round trip, and the refusals of a missing
file, an unknown format or version, a damaged file and an unreadable header, each with a
message that says what to do."""

import hashlib
import json

import numpy as np
import pytest

from core.errors import InvalidModelFile, MissingModelFile, UnsupportedVersion
from core.io.storage import load_weights, save_weights

REMAKE = "python -m core.training.example"
META = {"format_version": 2, "data": "synthetic", "command": REMAKE, "metrics": {"error": 1.5}}


@pytest.fixture
def saved(tmp_path):
    arrays = {"weights": np.arange(12, dtype=np.float32).reshape(3, 4),
              "ids": np.array([3, 1, 2], np.int64)}
    save_weights("example", arrays, META, tmp_path)
    return tmp_path, arrays


def _header(directory):
    return json.loads((directory / "example.json").read_text())


def test_a_saved_file_reads_back_as_written(saved):
    directory, arrays = saved
    loaded, meta = load_weights("example", {1, 2}, directory, REMAKE)
    assert set(loaded) == set(arrays)
    for name, value in arrays.items():
        assert loaded[name].dtype == value.dtype
        np.testing.assert_array_equal(loaded[name], value)
    assert meta["format"] == "example" and meta["format_version"] == 2
    assert meta["arrays"]["weights"] == [[3, 4], "float32"]
    assert meta["metrics"] == META["metrics"]


def test_metadata_without_its_required_keys_is_not_written(tmp_path):
    with pytest.raises(ValueError, match="command"):
        save_weights("example", {"a": np.zeros(2)}, {"format_version": 1, "data": "x",
                                                     "metrics": {}}, tmp_path)
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("which", ["example.npz", "example.json"])
def test_a_missing_file_is_named_with_the_command_that_rebuilds_it(saved, which):
    directory, _ = saved
    (directory / which).unlink()
    with pytest.raises(MissingModelFile) as info:
        load_weights("example", {2}, directory, REMAKE)
    message = str(info.value)
    assert "example.npz" in message and "missing" in message
    assert f"Rebuild it with `{REMAKE}`" in message


def test_a_version_this_code_does_not_read_is_refused(saved):
    directory, _ = saved
    with pytest.raises(UnsupportedVersion) as info:
        load_weights("example", {1}, directory, REMAKE)
    message = str(info.value)
    assert "version 2" in message and "versions [1]" in message
    assert "Update the add-on, or retrain" in message and REMAKE in message


def test_a_file_of_another_format_is_refused(saved):
    directory, _ = saved
    header = _header(directory)
    header["format"] = "other"
    (directory / "example.json").write_text(json.dumps(header))
    with pytest.raises(UnsupportedVersion, match="format 'other'.*reads 'example'"):
        load_weights("example", {2}, directory, REMAKE)


def test_a_file_that_does_not_match_its_checksum_is_refused(saved):
    directory, arrays = saved
    # Other arrays under the old header: the .npz is valid but not the one described.
    header = (directory / "example.json").read_text()
    save_weights("example", dict(arrays, ids=np.array([1, 2, 3])), META, directory)
    (directory / "example.json").write_text(header)
    with pytest.raises(InvalidModelFile) as info:
        load_weights("example", {2}, directory, REMAKE)
    assert not isinstance(info.value, UnsupportedVersion)
    message = str(info.value)
    assert "checksum" in message and "damaged or was replaced" in message
    assert f"Rebuild it with `{REMAKE}`" in message


def test_a_damaged_header_is_refused(saved):
    directory, _ = saved
    (directory / "example.json").write_text('{"format": "example", ')
    with pytest.raises(InvalidModelFile, match="not readable JSON.*Rebuild it with"):
        load_weights("example", {2}, directory, REMAKE)


def test_a_truncated_archive_matching_its_header_is_refused(saved):
    directory, _ = saved
    npz = directory / "example.npz"
    npz.write_bytes(npz.read_bytes()[:40])
    header = _header(directory)
    header["sha256"] = hashlib.sha256(npz.read_bytes()).hexdigest()
    (directory / "example.json").write_text(json.dumps(header))
    with pytest.raises(InvalidModelFile, match="cannot be read.*Rebuild it with"):
        load_weights("example", {2}, directory, REMAKE)
