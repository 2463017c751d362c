"""Draw docs/architecture.png: the stages of the reconstruction as boxes, the data that flows
between them on the arrows, and the module (and public function) that holds each stage.

    .venv/bin/python tools/architecture.py [--out docs/architecture.png] [--table]

OpenCV and numpy drawing only.  Every module path and function name below is checked
against the source tree first (the script stops, naming what is missing, when the code has
moved: then fix STAGES).  ``--table`` also prints the stage -> module -> function -> paper
table of docs/architecture.md from the same list, so the picture and the table agree.
"""

import argparse
import re
import sys
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parent.parent

# key: (title, module path, public function, paper section, grid cell (row, column)).
STAGES = {
    "input": ("photo or video", "core/io/images.py", "read_image", "", (0, 0)),
    "video": ("best video frame", "core/detection/video.py", "best_frame", "1, 2.1", (0, 1)),
    "detection": ("face detection", "core/detection/detection.py", "best_face", "2.1", (0, 2)),
    "crop": ("200x200 crop", "core/detection/detection.py", "crop_face", "2.1", (0, 3)),
    "regression": ("regression", "core/landmarks/regression.py", "regress_corners", "2.2", (1, 0)),
    "refinement": ("refinement", "core/landmarks/refinement.py", "refine_corners", "2.3", (1, 1)),
    "plausibility": ("plausibility (Eq. 1)", "core/landmarks/plausibility.py",
                     "choose_configuration", "2.3, Eq. 1", (1, 2)),
    "descent": ("descent", "core/landmarks/descent.py", "descend", "beyond the paper", (1, 3)),
    "nose": ("nose tip", "core/landmarks/nose.py", "nose_candidates", "2.3, 2.4, 4", (1, 4)),
    "fit": ("MAP fit (Eq. 22)", "core/fitting/map_fit.py", "fit_landmarks", "4, Eq. 20-22",
            (2, 0)),
    "texture": ("texture", "core/texture/extraction.py", "extract_texture", "5", (2, 1)),
    "result": ("Reconstruction", "core/pipeline.py", "reconstruct", "", (2, 2)),
    "scene": ("Blender object", "addon/scene.py", "build_head", "", (2, 3)),
    "files": ("files", "core/io/export.py", "write_outputs", "", (2, 4)),
}
# Further modules shown inside a box (checked too): key -> [(module, function), ...].
EXTRA = {
    "detection": [("core/detection/proposals.py", "haar_cascade"),
                  ("core/detection/scoring.py", "platt_probability")],
    "texture": [("core/texture/illumination.py", "correct_colours")],
    "result": [("core/result.py", "Reconstruction")],
    "fit": [("core/model/morphable_model.py", "load_model"),
            ("core/fitting/synthesis.py", "fit_synthesis")],
    "descent": [("core/landmarks/cnn.py", "refine_with_cnn"),
                ("core/landmarks/outline_net.py", "refine_outline")],
}
# Arrows: (from, to, label lines).
EDGES = [
    ("input", "video", ["a video"]),
    ("video", "detection", ["image (H,W,3)", "uint8"]),
    ("detection", "crop", ["Detection", "box, score, angle"]),
    ("crop", "regression", ["FaceCrop 200x200 (grey)"]),
    ("regression", "refinement", ["corner", "estimates (6,2)"]),
    ("refinement", "plausibility", ["blobs", "(per corner)"]),
    ("plausibility", "descent", ["configuration", "(6,2)"]),
    ("descent", "nose", ["points (51,2)", "crop px"]),
    ("nose", "fit", ["points (51,2) image px (crop.to_original)"]),
    ("fit", "texture", ["Pose +", "coefficients"]),
    ("texture", "result", ["textures,", "lighting"]),
    ("result", "scene", ["Reconstruction"]),
]
NOTES = {
    "input": ["a photo: image (H,W,3) uint8", "RGB, y down, origin top-left"],
    "video": ["most confident,", "most frontal frame"],
    "detection": ["Haar proposals,", "RBF SVM, Platt p", "(+ mirror, turned copies)"],
    "crop": ["square about the box,", "turned upright by", "Detection.angle"],
    "regression": ["kernel ridge arrays,", "voting"],
    "refinement": ["RBF SVM per corner,", "blob threshold"],
    "plausibility": ["most plausible", "blob configuration"],
    "descent": ["learned steps (the 45 others", "from PointPrior's mean); small", "CNNs move 7 points, the jaw"],
    "nose": ["candidates given the", "corners; model-based", "choice optional"],
    "fit": ["shape, expression, pose to", "the points; option: analysis-", "by-synthesis (Eq. 25)"],
    "texture": ["visibility, mirroring,", "fill; side light", "divided out"],
    "result": ["the one value that", "crosses to Blender", "and to files"],
    "scene": ["mesh, materials,", "53 shape keys"],
    "files": ["head.obj, textures,", "preview.png, result.json"],
}

S = 2                           # drawn at twice the size, then shrunk (smooth edges)
BOX_W, BOX_H = 300, 176
COL_GAP, ROW_GAP = 150, 160
MARGIN_X, MARGIN_Y = 40, 110
FONT = cv2.FONT_HERSHEY_SIMPLEX
INK = (40, 40, 40)
GREY = (110, 110, 110)
BLUE = (150, 90, 30)            # BGR
ROW_FILL = [(250, 240, 228), (232, 244, 236), (230, 238, 250)]
ROW_NAMES = ["core/detection/ (+ core/io/images.py)",
             "core/landmarks/locating.py: locate_in_image, run twice (again in the square of the "
             "points found, turned upright)",
             "core/fitting/, core/texture/, core/pipeline.py, addon/"]


def check_tree():
    """Every module exists and defines its function or class; returns the list of problems."""
    problems = []
    pairs = [(m, f) for (_, m, f, _, _) in STAGES.values()]
    pairs += [p for extra in EXTRA.values() for p in extra]
    for module, name in pairs:
        path = ROOT / module
        if not path.is_file():
            problems.append(f"{module} does not exist")
        elif not re.search(rf"^\s*(def|class) {name}\b", path.read_text(), re.M):
            problems.append(f"{module} defines no {name}")
    return problems


def box_rect(key):
    row, col = STAGES[key][4]
    x = MARGIN_X + col * (BOX_W + COL_GAP)
    y = MARGIN_Y + row * (BOX_H + ROW_GAP)
    return x, y, BOX_W, BOX_H


def text(img, s, x, y, scale=0.5, colour=INK, thick=1, centre=False):
    size = cv2.getTextSize(s, FONT, scale * S, thick * S)[0]
    if centre:
        x -= size[0] / S / 2
    cv2.putText(img, s, (int(x * S), int(y * S)), FONT, scale * S, colour, thick * S, cv2.LINE_AA)
    return size[0] / S


def arrow(img, points, colour=BLUE):
    pts = [(int(px * S), int(py * S)) for px, py in points]
    for a, b in zip(pts[:-2], pts[1:-1]):
        cv2.line(img, a, b, colour, 2 * S, cv2.LINE_AA)
    a, b = pts[-2], pts[-1]
    tip = 14 * S / max(1.0, float(np.hypot(b[0] - a[0], b[1] - a[1])))
    cv2.arrowedLine(img, a, b, colour, 2 * S, cv2.LINE_AA, tipLength=tip)


def draw_box(img, key):
    title, module, function, paper, (row, _) = STAGES[key]
    x, y, w, h = box_rect(key)
    cv2.rectangle(img, (x * S, y * S), ((x + w) * S, (y + h) * S), (255, 255, 255), -1)
    cv2.rectangle(img, (x * S, y * S), ((x + w) * S, (y + h) * S), INK, 2 * S, cv2.LINE_AA)
    text(img, title, x + w / 2, y + 26, 0.62, INK, 2, centre=True)
    if paper:
        paper = paper if paper.startswith("beyond") else f"paper {paper}"
        text(img, paper, x + w / 2, y + 46, 0.42, GREY, centre=True)
    yy = y + 70
    for line in NOTES.get(key, []):
        text(img, line, x + w / 2, yy, 0.44, INK, centre=True)
        yy += 18
    lines = [f"{module}: {function}"] + [f"{m}" for m, _ in EXTRA.get(key, [])]
    yy = y + h - 10 - 17 * (len(lines) - 1)
    for line in lines:
        wide = cv2.getTextSize(line, FONT, 0.40 * S, S)[0][0] / S
        text(img, line, x + 8, yy, 0.40 * min(1.0, (w - 16) / wide), BLUE)
        yy += 17


def label(img, lines, cx, y_bottom):
    y = y_bottom - 16 * (len(lines) - 1)
    for line in lines:
        text(img, line, cx, y, 0.44, INK, centre=True)
        y += 16


def draw(out):
    cols = max(c for *_, (r, c) in STAGES.values()) + 1
    rows = max(r for *_, (r, c) in STAGES.values()) + 1
    width = 2 * MARGIN_X + cols * BOX_W + (cols - 1) * COL_GAP
    height = MARGIN_Y + rows * BOX_H + (rows - 1) * ROW_GAP + 40
    img = np.full((height * S, width * S, 3), 255, np.uint8)
    text(img, "Likeness: the stages of one reconstruction and what flows between them "
         "(Breuer et al. 2007, sections)", MARGIN_X, 34, 0.7, INK, 2)
    text(img, "python tools/architecture.py draws this from the source tree; "
         "the blue lines name the module and its public function", MARGIN_X, 58, 0.46, GREY)
    # Row bands (the package each row lives in).
    for r in range(rows):
        keys = [k for k, v in STAGES.items() if v[4][0] == r]
        x0 = min(box_rect(k)[0] for k in keys) - 16
        x1 = max(box_rect(k)[0] + BOX_W for k in keys) + 16
        y0 = MARGIN_Y + r * (BOX_H + ROW_GAP) - 34
        y1 = y0 + BOX_H + 50
        cv2.rectangle(img, (x0 * S, y0 * S), (x1 * S, y1 * S), ROW_FILL[r], -1)
        wide = cv2.getTextSize(ROW_NAMES[r], FONT, 0.48 * S, S)[0][0] / S
        text(img, ROW_NAMES[r], x1 - 10 - wide, y0 + 22, 0.48, GREY, 1)
    for key in STAGES:
        draw_box(img, key)
    # The photo goes to detection directly; a video through its best frame.
    x, y, w, h = box_rect("input")
    dx = box_rect("detection")[0]
    yb = y + h + 36
    arrow(img, [(x + w / 2, y + h), (x + w / 2, yb), (dx + BOX_W / 2, yb),
                (dx + BOX_W / 2, y + h)])
    text(img, "a photo: image (H,W,3) uint8", x + w / 2 + 8, yb - 6, 0.44, INK)
    for a, b, lines in EDGES:
        ax, ay, aw, ah = box_rect(a)
        bx, by, bw, bh = box_rect(b)
        if STAGES[a][4][0] == STAGES[b][4][0]:          # same row: straight right
            yy = ay + ah / 2
            arrow(img, [(ax + aw, yy), (bx, yy)])
            label(img, lines, (ax + aw + bx) / 2, yy - 10)
        else:                                           # next row: down, back left, down
            mid = ay + ah + (by - ay - ah) / 2 + 8
            arrow(img, [(ax + aw / 2, ay + ah), (ax + aw / 2, mid), (bx + bw / 2, mid),
                        (bx + bw / 2, by)])
            label(img, lines, (ax + aw / 2 + bx + bw / 2) / 2, mid - 8)
    # Given points skip the search: parse_landmarks -> the fit.
    fx, fy, fw, fh = box_rect("fit")
    text(img, "or the points given (dict, POINTS.json, .pts, (51,2)):", fx + fw / 2 + 10, fy - 58,
         0.42, INK)
    text(img, "core/landmarks/points.py: parse_landmarks", fx + fw / 2 + 10, fy - 42, 0.42, BLUE)
    # The Reconstruction also goes to the files (io/export.py), not only to Blender.
    rx, ry, rw, rh = box_rect("result")
    ex, ey, ew, eh = box_rect("files")
    yb = ry + rh + 36
    arrow(img, [(rx + rw / 2, ry + rh), (rx + rw / 2, yb), (ex + ew / 2, yb),
                (ex + ew / 2, ey + eh)])
    text(img, "Reconstruction", (rx + ex + ew) / 2 + 40, yb - 6, 0.44, INK, centre=True)
    small = cv2.resize(img, (width, height), interpolation=cv2.INTER_AREA)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(out), small, [cv2.IMWRITE_PNG_COMPRESSION, 9])
    return out


def table():
    rows = ["| stage | module | public function | paper |", "|---|---|---|---|"]
    for title, module, function, paper, _ in STAGES.values():
        rows.append(f"| {title} | `{module}` | `{function}` | {paper or '-'} |")
    return "\n".join(rows)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(ROOT / "docs" / "architecture.png"))
    parser.add_argument("--table", action="store_true", help="also print the markdown table")
    args = parser.parse_args(argv)
    problems = check_tree()
    if problems:
        print("The picture names code that is not there (fix STAGES / EXTRA):\n  "
              + "\n  ".join(problems), file=sys.stderr)
        return 1
    print(f"wrote {draw(args.out)}")
    if args.table:
        print(table())
    return 0


if __name__ == "__main__":
    sys.exit(main())
