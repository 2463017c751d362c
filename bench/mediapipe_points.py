"""MediaPipe Face Mesh's six corners and nose tip for the faces of bench/corners.py, as a JSON cache.

Runs under a separate interpreter that has mediapipe 0.10.14 (the last wheels that bundle the
legacy Face Mesh model; the 1.x wheels download theirs).  Never install mediapipe into the
project's .venv: it brings opencv-contrib-python, which clashes with opencv-python-headless.

    python3.11 -m venv /tmp/mpvenv
    /tmp/mpvenv/bin/pip install numpy==1.26.4 mediapipe==0.10.14
    .venv/bin/python bench/corners.py --sets faces68,smoke --mediapipe-faces bench/out/mediapipe_faces.json
    OMP_NUM_THREADS=1 /tmp/mpvenv/bin/python bench/mediapipe_points.py \\
        bench/out/mediapipe_faces.json bench/out/mediapipe_points.json
    OMP_NUM_THREADS=1 .venv/bin/python bench/corners.py --methods descent,dlib,mediapipe \\
        --mediapipe-points bench/out/mediapipe_points.json ...

This script imports nothing of ``core/`` (the project's packages live in the other venv); the
faces file that bench/corners.py writes names the images and squares around the annotated faces.

Input, the faces file: ``{"faces": [{"key", "image", "size": [w, h], "square": [cx, cy,
side]}, ...]}``, original image px (x right, y down, origin top-left); ``square`` is
``core.training.corner_data.reference_square`` of the annotated six corners (about 2.5
outer-eye-corner distances wide), used only to pick the annotated face among those found and,
where Face Mesh finds none there, to crop around it.

Output: ``{"format", "mediapipe", "model", "indices", "points": {key: {"seven": [[x, y] x 7]
or null, "found": "image" | "crop" | "crop2" | null, "seconds"}}}``.  ``seven`` is in
original image px, in the order of ``core.landmarks.points.NAMES`` (right eye outer, right
eye inner, left eye inner, left eye outer, mouth right, mouth left, nose tip; "right" is the
person's right, the image's left), from Face Mesh's 468 points ``MESH_SEVEN`` = 33, 133, 362,
263, 61, 291, 1 (``refine_landmarks=False``: no iris model).  Face Mesh's points follow its
mesh, not the iBUG annotation; bench/corners.py reports the per-point mean offset.

How a face is found: Face Mesh (``static_image_mode=True``, its own short-range face detector,
up to ``MAX_FACES`` faces) on the whole image.  Each face found belongs to the annotated face
of that image whose square's centre is nearest its six points' mean; of the faces that belong
to an annotated face and whose 468-point bounding box holds its centre (dlib's rule in
bench/corners.py), the nearest is its.  (Without the first condition, a neighbour's mesh in a
group photo holds a face that MediaPipe missed; the mesh's own box is too tight for the
project's rule of detection boxes, ``core.training.face_boxes.box_holds``: in a turned face
the far outer eye corner lies on its edge.)  Otherwise the face counts as a miss of MediaPipe's
detector and Face Mesh runs again on a square crop around the annotated face (``square``'s
side x 1.5, then x 3, so its detector sees a large face; padded with black where it leaves
the image); ``found`` says which pass found it, null when none did.  ``seconds``: the whole
image's pass (detector + mesh, model loading not counted), plus the crop passes where they ran.
"""

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

#: Face Mesh vertex of each of the seven named points, in core.landmarks.points.NAMES order.
MESH_SEVEN = (33, 133, 362, 263, 61, 291, 1)
#: The most faces Face Mesh returns per image (the dlib examples have up to 7 in one photo).
MAX_FACES = 20
#: Crop sides, in units of the annotated square's side, tried when the whole image misses.
CROP_SCALES = (1.5, 3.0)
FORMAT = "likeness-mediapipe-points 1"


def mesh_points(face_mesh, image):
    """Face Mesh's faces in ``image`` (H, W, 3) uint8 RGB: a list of (468, 2) px arrays."""
    result = face_mesh.process(image)
    h, w = image.shape[:2]
    return [np.array([[p.x * w, p.y * h] for p in face.landmark], float)
            for face in (result.multi_face_landmarks or [])]


def nearest_face(faces, centre, centres):
    """The face for the annotated face at ``centre`` (2,) px among ``faces`` [(468, 2) px]:
    of those nearer to it than to any other of the image's annotated ``centres`` (k, 2) and
    whose bounding box holds it, the one whose six points' mean is nearest; else None."""
    centres = np.asarray(centres, float)
    held = []
    for f in faces:
        mean = f[list(MESH_SEVEN[:6])].mean(axis=0)
        near = np.sum((centres - mean) ** 2, axis=1)
        if (np.sum((centre - mean) ** 2) <= near.min()
                and np.all(f.min(0) <= centre) and np.all(centre <= f.max(0))):
            held.append((np.sum((centre - mean) ** 2), f))
    return min(held, key=lambda h: h[0])[1] if held else None


def square_crop(image, centre, side):
    """A (side, side, 3) crop of ``image`` centred on ``centre``, black outside the image,
    and the original px of its top-left corner."""
    side = int(round(side))
    x0, y0 = (np.round(centre - side / 2)).astype(int)
    h, w = image.shape[:2]
    out = np.zeros((side, side, 3), np.uint8)
    xs, ys = max(x0, 0), max(y0, 0)
    xe, ye = min(x0 + side, w), min(y0 + side, h)
    if xe > xs and ye > ys:
        out[ys - y0:ye - y0, xs - x0:xe - x0] = image[ys:ye, xs:xe]
    return out, np.array([x0, y0], float)


def locate(face_mesh, image, square, centres, whole=None):
    """(seven (7, 2) original px or None, how it was found, seconds) for one annotated face
    (``square`` [cx, cy, side] px; ``centres`` (k, 2) px: the centres of all annotated faces
    of the image, its own among them); ``whole``: the whole image's (faces, seconds) when
    already computed."""
    centre, side = np.asarray(square[:2], float), float(square[2])
    if whole is None:
        t = time.perf_counter()
        whole = (mesh_points(face_mesh, image), time.perf_counter() - t)
    faces, seconds = whole
    face = nearest_face(faces, centre, centres)
    if face is not None:
        return face[list(MESH_SEVEN)], "image", seconds
    for scale, how in zip(CROP_SCALES, ("crop", "crop2")):
        crop, origin = square_crop(image, centre, side * scale)
        t = time.perf_counter()
        faces = [f + origin for f in mesh_points(face_mesh, crop)]
        seconds += time.perf_counter() - t
        face = nearest_face(faces, centre, centres)
        if face is not None:
            return face[list(MESH_SEVEN)], how, seconds
    return None, None, seconds


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("faces", help="the faces file bench/corners.py --mediapipe-faces wrote")
    ap.add_argument("out", help="the points cache to write (JSON)")
    ap.add_argument("--draw", default=None, metavar="PNG",
                    help="also draw the seven points of the first face on its image, to check")
    args = ap.parse_args()
    try:
        import cv2
        import mediapipe as mp
    except ImportError as exc:
        sys.exit(f"{exc}: run this under an interpreter with mediapipe 0.10.14 (see the "
                 "module docstring); never install it into the project's .venv.")
    faces = json.loads(Path(args.faces).read_text())["faces"]
    face_mesh = mp.solutions.face_mesh.FaceMesh(static_image_mode=True, max_num_faces=MAX_FACES,
                                                refine_landmarks=False)
    out, wholes, counts = {}, {}, {"image": 0, "crop": 0, "crop2": 0, None: 0}
    centres = {}
    for face in faces:
        centres.setdefault(face["image"], []).append(face["square"][:2])
    for i, face in enumerate(faces):
        path = face["image"]
        bgr = cv2.imdecode(np.fromfile(path, np.uint8), cv2.IMREAD_COLOR)
        if bgr is None:
            sys.exit(f"cannot read {path}")
        if [bgr.shape[1], bgr.shape[0]] != list(face["size"]):
            sys.exit(f"{path} decodes as {bgr.shape[1]}x{bgr.shape[0]} px here, but "
                     f"{face['size'][0]}x{face['size'][1]} in the project's read_image: the "
                     "points would not be in the same pixels")
        rgb = np.ascontiguousarray(bgr[..., ::-1])
        whole = wholes.get(path)
        if whole is None:
            t = time.perf_counter()
            whole = wholes[path] = (mesh_points(face_mesh, rgb), time.perf_counter() - t)
        seven, how, seconds = locate(face_mesh, rgb, face["square"], centres[path], whole)
        counts[how] += 1
        out[face["key"]] = {"seven": None if seven is None else seven.round(3).tolist(),
                            "found": how, "seconds": round(seconds, 4)}
        if args.draw and i == 0 and seven is not None:
            draw(cv2, bgr, seven, face["square"], args.draw)
        if (i + 1) % 100 == 0:
            print(f"{i + 1} of {len(faces)} faces", flush=True)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps({
        "format": FORMAT, "mediapipe": mp.__version__,
        "model": f"solutions.face_mesh.FaceMesh(static_image_mode=True, max_num_faces="
                 f"{MAX_FACES}, refine_landmarks=False); crops x{CROP_SCALES} on a miss",
        "indices": list(MESH_SEVEN), "faces_file": str(args.faces),
        "points": out}, indent=1))
    print(f"{len(out)} faces: found in the whole image {counts['image']}, in a crop around the "
          f"annotated face {counts['crop']} + {counts['crop2']}, not at all {counts[None]}; "
          f"wrote {args.out}")


def draw(cv2, bgr, seven, square, path):
    """The seven points (numbered in NAMES order) on the face's square, 4x enlarged, to PNG."""
    crop, origin = square_crop(bgr, np.asarray(square[:2], float), float(square[2]) * 1.2)
    k = max(1, int(600 / crop.shape[0]))
    big = cv2.resize(crop, None, fx=k, fy=k, interpolation=cv2.INTER_CUBIC)
    colours = [(0, 0, 255), (0, 128, 255), (0, 200, 0), (255, 0, 0), (255, 0, 255),
               (255, 255, 0), (255, 255, 255)]
    for n, ((x, y), c) in enumerate(zip((seven - origin) * k, colours)):
        cv2.circle(big, (int(x), int(y)), 4, c, -1)
        cv2.putText(big, str(n), (int(x) + 5, int(y) - 5), cv2.FONT_HERSHEY_SIMPLEX, 0.6, c, 2)
    cv2.imwrite(path, big)


if __name__ == "__main__":
    main()
