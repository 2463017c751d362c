"""The overview picture of a folder's run (core.io.export.contact_sheet)."""

import numpy as np

from core.io.export import contact_sheet


def _text_rows(tile):
    tile = tile.astype(int)
    return np.flatnonzero((tile[..., 0] - tile[..., 2] > 60).any(1))


def test_a_failed_tile_shows_the_whole_reason_wrapped():
    """A failure's caption is written whole on its tile, over several lines: a message with
    '.' and ':' in a path is not cut at the first of them."""
    reason = ("failed: photos/broken.jpg: the file is not an image OpenCV can decode. Convert "
              "it to PNG or JPEG and try again; the other photos were reconstructed.")
    sheet = contact_sheet([(None, reason)], columns=1, width=384)
    assert sheet.shape == (192 + 28, 384, 3)
    rows = _text_rows(sheet)
    assert len(rows) and rows.max() - rows.min() > 2 * 18        # three lines
    short = contact_sheet([(None, "failed: photos/broken")], columns=1, width=384)
    assert _text_rows(short).max() - _text_rows(short).min() < 18   # one line


def test_a_preview_tile_keeps_its_picture_and_one_caption_line():
    preview = np.zeros((100, 200, 3), np.uint8)
    preview[:, 100:] = 200
    sheet = contact_sheet([(preview, "anna.png: landmark error 2.1 px")] * 2, columns=2)
    assert sheet.shape == (192 + 28, 2 * 384, 3)
    assert sheet[:192, :192].mean() < 10 and sheet[:192, 200:384].mean() > 190
    assert (sheet[192:] > 200).any()                             # the caption


def _reference_obj(result, mtl_name):
    """The OBJ text written one line at a time (the plain form of write_obj's writer)."""
    v = result.vertices
    lines = [f"# Likeness head: {len(v)} vertices, metres, y up, face along +z; the neutral "
             "face (the expression fitted to the photo is in result.json)",
             f"mtllib {mtl_name}", "o LikenessHead"]
    lines += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in v.tolist()]
    lines += [f"vt {u:.6f} {w:.6f}" for u, w in result.uv.tolist()]
    starts = np.concatenate([[0], np.cumsum(result.face_sizes[:-1])]).astype(int)
    for k, name in enumerate(result.material_names):
        faces = np.flatnonzero(result.face_material == k)
        if not len(faces):
            continue
        lines += [f"usemtl {name}", "s 1"]
        for f in faces:
            s, n = starts[f], int(result.face_sizes[f])
            lines.append("f " + " ".join(f"{result.face_corners[i] + 1}/"
                                         f"{result.face_corner_uv[i] + 1}"
                                         for i in range(s, s + n)))
    return "\n".join(lines) + "\n"


def test_the_obj_is_the_plain_line_by_line_text(tmp_path):
    """Triangles and quads mixed, materials interleaved and one without faces: the same
    text as writing it one line at a time."""
    from types import SimpleNamespace

    from core.io.export import write_obj
    rng = np.random.default_rng(3)
    sizes = rng.choice([3, 4], 40).astype(np.int8)
    corners = rng.integers(0, 30, int(sizes.sum())).astype(np.int32)
    mesh = SimpleNamespace(
        vertices=rng.normal(0, 0.1, (30, 3)).astype(np.float32),
        uv=rng.random((25, 2)).astype(np.float32), face_sizes=sizes, face_corners=corners,
        face_corner_uv=rng.integers(0, 25, len(corners)).astype(np.int32),
        face_material=rng.choice([0, 2], 40).astype(np.int8),
        material_names=("M_Face", "M_Unused", "M_Teeth"),
        textures={}, material_colors={"M_Teeth": (0.9, 0.9, 0.85, 1.0)})
    mesh.vertices[0] = [-0.0, 0.0000004, -1e-7]                  # signed zeros after rounding
    written = write_obj(mesh, tmp_path / "head.obj")
    assert written["obj"].read_text() == _reference_obj(mesh, "head.mtl")
    assert "M_Unused" in written["mtl"].read_text()
