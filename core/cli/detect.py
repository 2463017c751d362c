"""``python -m core detect PATH --json OUT.json``: faces of an image or a video as JSON.

Writes ``{"image_size": [w, h], "faces": [{"box": [x, y, w, h], "score": p, "angle": a,
"frame": n}, ...]}``, best first: boxes in original pixels (x right, y down, origin
top-left), turned by ``angle`` degrees about their centre for a rolled head (0: upright;
core.detection.crop's convention), score = calibrated probability (core.detection).
For a video, each face also has its ``frame`` (0-based), ``track`` (the person it belongs to,
0 = the clip's subject) and ``frontality`` / ``sharpness`` / ``size`` (core.detection.video),
the faces are those of every examined frame in the ranking of
core.detection.video.best_frame (the chosen face first), and the JSON adds ``"frame"`` and
``"track"`` (the choice) and ``"tracks"``: [{"track", "frames": [first, last], "faces",
"size", "sharpness", "weight", "best_frame"}, ...], subject first.
"""

import json
import sys
from pathlib import Path

from ..detection.detection import PROPOSALS, DetectionConfig, detect_faces
from ..errors import LikenessError, NoFaceFound
from ..io.images import read_image
from ..detection.video import VIDEO_MIN_FACE_FRACTION, VideoConfig, best_frame, is_video

__all__ = ["add_parser", "run_detect", "detect_file"]


def add_parser(subparsers):
    """Register the ``detect`` subcommand on an argparse subparsers object."""
    p = subparsers.add_parser("detect", help="find faces in an image or a video",
                              description=__doc__.split("\n")[0])
    p.add_argument("path", help="an image (.jpg, .png, ...) or a video (.mp4, .avi, ...)")
    p.add_argument("--json", dest="json_out", help="write the result here (default: stdout)")
    p.add_argument("--min-face", type=float, default=DetectionConfig.min_face,
                   help="smallest face box side searched, px (default %(default)s)")
    p.add_argument("--min-face-fraction", type=float, default=None,
                   help="smallest face as a fraction of the shorter side (default "
                        f"{DetectionConfig.min_face_fraction} for images, "
                        f"{VIDEO_MIN_FACE_FRACTION} for videos)")
    p.add_argument("--threshold", type=float, default=DetectionConfig.threshold,
                   help="smallest probability reported (default %(default)s)")
    p.add_argument("--proposals", choices=PROPOSALS, default=DetectionConfig.proposals,
                   help="candidate windows from OpenCV's Haar cascade (haar), the pure-numpy "
                        "cascade, the numpy HOG filters (hog), or auto: haar where OpenCV is "
                        "installed (default %(default)s)")
    p.add_argument("--stride", type=int, default=1, help="video: examine every n-th frame")
    # exit codes: 0 faces found, 1 no face (the JSON lists none), 2 unreadable input
    p.set_defaults(func=run_detect)
    return p


def detect_file(path, detection=DetectionConfig(), stride=1, progress=None):
    """The JSON-ready dict for an image or a video file."""
    path = Path(path)
    if is_video(path):
        result = best_frame(path, VideoConfig(stride=stride,
                                              min_face_fraction=detection.min_face_fraction),
                            progress=progress, detection=detection)
        h, w = result.image.shape[:2]
        faces = [{"box": [round(v, 2) for v in d.box], "score": d.score, "angle": d.angle,
                  "frame": d.frame, "track": t, "frontality": round(m[0], 4),
                  "sharpness": round(m[1], 4), "size": round(m[2], 4)}
                 for d, t, m in zip(result.detections, result.detection_tracks,
                                    result.measures)]
        tracks = [{"track": t.index, "frames": list(t.frames), "faces": len(t.detections),
                   "size": round(t.size, 4), "sharpness": round(t.sharpness, 4),
                   "weight": round(t.weight, 4), "best_frame": t.best.frame}
                  for t in result.tracks]
        return {"image_size": [w, h], "frame": result.frame_index, "track": result.track,
                "tracks": tracks, "faces": faces}
    else:
        image = read_image(path)
        h, w = image.shape[:2]
        faces = [{"box": [round(v, 2) for v in d.box], "score": d.score, "angle": d.angle}
                 for d in detect_faces(image, detection)]
    return {"image_size": [w, h], "faces": faces}


def run_detect(args):
    """The ``detect`` subcommand; returns the process exit code."""
    code = 0
    try:
        video = is_video(args.path)
        fraction = args.min_face_fraction if args.min_face_fraction is not None else (
            VIDEO_MIN_FACE_FRACTION if video else DetectionConfig.min_face_fraction)
        detection = DetectionConfig(min_face=args.min_face, min_face_fraction=fraction,
                                    threshold=args.threshold, proposals=args.proposals)
        # A clip is searched as a reconstruction searches it (VideoConfig.frame_detection).
        progress = (lambda f, msg: print(f"{100 * f:5.1f}%  {msg}", file=sys.stderr)) \
            if args.json_out else None
        out = detect_file(args.path, detection, args.stride, progress)
        if not out["faces"]:
            raise NoFaceFound("No face was found in the image. Use a photo with a face seen "
                              f"from the front, at least {args.min_face:g} px tall.")
    except NoFaceFound as exc:
        # Not finding a face is an answer: the JSON says so (exit code 1).
        print(f"likeness detect: {exc}", file=sys.stderr)
        out = {"image_size": _size(args.path), "faces": []}
        code = 1
    except LikenessError as exc:
        print(f"likeness detect: {exc}", file=sys.stderr)
        return 2
    text = json.dumps(out, indent=1)
    if args.json_out:
        Path(args.json_out).write_text(text + "\n")
        print(f"{len(out['faces'])} face(s) -> {args.json_out}", file=sys.stderr)
    else:
        print(text)
    return code


def _size(path):
    """[w, h] of an image or of a video's frames (for the JSON of a face-free input)."""
    path = Path(path)
    if is_video(path):
        import cv2
        cap = cv2.VideoCapture(str(path))
        size = [int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)), int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT))]
        cap.release()
        return size
    image = read_image(path)
    return [image.shape[1], image.shape[0]]
