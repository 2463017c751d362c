"""Files from a Reconstruction: OBJ + MTL + texture PNGs, preview.png and result.json.

OBJ coordinates are metres, y up, the face looking along +z (the OBJ convention; Blender's
importer turns y up into z up).  UVs keep the model's tiles (u in [k, k+1) for material
tile k): each textured material has its own image, and viewers repeat the texture.
"""

import json
from dataclasses import dataclass
from numbers import Integral
from pathlib import Path

import numpy as np

from ..errors import InvalidInput
from .images import read_image, write_image
from .preview import render_preview, render_segmentation, with_segmentation
from ..detection.video import read_frame

__all__ = ["OutputConfig", "write_obj", "write_outputs", "contact_sheet"]


@dataclass(frozen=True)
class OutputConfig:
    """What ``write_outputs`` writes beside the head (a preset's ``outputs``).

    preview_size: the side of each of the preview's square tiles, px (the photo with the
    fit over it beside the turned head; at least 128); its segmentation panel is a third
    of it tall."""

    preview_size: int = 512

    def __post_init__(self):
        if not (isinstance(self.preview_size, Integral) and not isinstance(self.preview_size, bool)
                and self.preview_size >= 128):
            raise InvalidInput("outputs preview_size is the preview's tile side in pixels, a "
                               f"whole number of at least 128; got {self.preview_size!r}.")


def _texture_name(material):
    return "texture.png" if material == "M_Face" else f"texture_{material[2:].lower()}.png"


def write_obj(result, path):
    """Write ``path`` (.obj) and the .mtl and texture images beside it; return the paths."""
    path = Path(path)
    mtl = path.with_suffix(".mtl")
    v = result.vertices
    header = [f"# Likeness head: {len(v)} vertices, metres, y up, face along +z; the neutral "
              "face (the expression fitted to the photo is in result.json)",
              f"mtllib {mtl.name}", "o LikenessHead", ""]
    parts = ["\n".join(header),
             ("v %.6f %.6f %.6f\n" * len(v)) % tuple(v.ravel().tolist()),
             ("vt %.6f %.6f\n" * len(result.uv)) % tuple(result.uv.ravel().tolist())]
    sizes = result.face_sizes.astype(np.int64)
    starts = np.concatenate([[0], np.cumsum(sizes[:-1])])
    pairs = np.stack([result.face_corners + 1, result.face_corner_uv + 1], 1).astype(np.int64)
    line = {n: "f" + " %d/%d" * n + "\n" for n in np.unique(sizes).tolist()}
    for k, name in enumerate(result.material_names):
        faces = np.flatnonzero(result.face_material == k)
        if not len(faces):
            continue
        n = sizes[faces]
        corners = np.repeat(starts[faces] - np.cumsum(n) + n, n) + np.arange(n.sum())
        body = "".join(line[c] for c in n.tolist()) % tuple(pairs[corners].ravel().tolist())
        parts.append(f"usemtl {name}\ns 1\n" + body)
    path.write_text("".join(parts))
    written = {"obj": path, "mtl": mtl}
    m = []
    for name in result.material_names:
        m.append(f"newmtl {name}")
        if name in result.textures:
            tex = path.parent / _texture_name(name)
            write_image(tex, result.textures[name])
            written[name] = tex
            m += ["Kd 1.000 1.000 1.000", f"map_Kd {tex.name}"]
        else:
            r, g, b, a = result.material_colors.get(name, (0.8, 0.8, 0.8, 1.0))
            m += [f"Kd {r:.3f} {g:.3f} {b:.3f}", f"d {a:.3f}"]
        m += ["Ks 0.000 0.000 0.000", "illum 1", ""]
    mtl.write_text("\n".join(m))
    return written


def write_outputs(result, out_dir, image=None, config=OutputConfig()):
    """head.obj, head.mtl, the textures, preview.png and result.json in ``out_dir``.

    image: the photo (H,W,3) uint8 for the preview (the segmentation the texture was taken
    with, ``result.segmentation``, set into its corner); read from ``result.source`` if None
    (for a video, its chosen frame ``result.frame``); config: ``OutputConfig`` (the preview's
    size).  Returns name -> path of everything written.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = write_obj(result, out / "head.obj")
    if image is None and result.source:
        image = (read_frame(result.source, result.frame) if result.frame >= 0
                 else read_image(result.source))
    if image is not None:
        written["preview"] = out / "preview.png"
        size = config.preview_size
        write_image(written["preview"], with_segmentation(
            render_preview(result, image, size),
            render_segmentation(result, image, height=size // 3), size))
    summary = result.summary()
    summary["files"] = {k: Path(p).name for k, p in written.items()}
    written["json"] = out / "result.json"
    written["json"].write_text(json.dumps(summary, indent=1) + "\n")
    return written


def contact_sheet(tiles, columns=4, width=384):
    """One picture of many results, to look over a folder's run at a glance: ``tiles`` is a
    list of (preview image (H,W,3) uint8 RGB or None for a failed photo, caption); each
    preview (with its segmentation panel, ``write_outputs``) is scaled to ``width`` px wide,
    keeping the shape of the tallest preview, with its caption under it (a failed one is a
    dark tile with the whole caption, why it failed, wrapped over it), ``columns`` to a row.
    Returns (H,W,3) uint8 RGB."""
    import textwrap

    import cv2
    shapes = [np.shape(image)[:2] for image, _ in tiles if image is not None]
    height = max([width // 2] + [int(round(width * h / max(w, 1))) for h, w in shapes])
    caption = 28
    sheet_tiles = []
    for image, text in tiles:
        tile = np.full((height + caption, width, 3), 32, np.uint8)
        if image is not None:
            image = np.asarray(image)
            h = min(int(round(width * image.shape[0] / max(image.shape[1], 1))), height)
            tile[:h] = cv2.resize(image, (width, h), interpolation=cv2.INTER_AREA)
            cv2.putText(tile, str(text)[:60], (6, height + 19), cv2.FONT_HERSHEY_SIMPLEX, 0.45,
                        (235, 235, 235), 1, cv2.LINE_AA)
        else:
            tile[:height] = 64
            lines = textwrap.wrap(str(text), width * 60 // 384) or [""]
            for k, line in enumerate(lines[:(height + caption - 10) // 18]):
                cv2.putText(tile, line, (6, 19 + 18 * k), cv2.FONT_HERSHEY_SIMPLEX, 0.45,
                            (255, 140, 120), 1, cv2.LINE_AA)
        sheet_tiles.append(tile)
    if not sheet_tiles:
        raise ValueError("contact_sheet needs at least one tile")
    rows = -(-len(sheet_tiles) // columns)
    blank = np.full_like(sheet_tiles[0], 20)
    sheet_tiles += [blank] * (rows * columns - len(sheet_tiles))
    return np.vstack([np.hstack(sheet_tiles[r * columns:(r + 1) * columns])
                      for r in range(rows)])
