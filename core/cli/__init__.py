"""Command line: ``python -m core <command> ...`` (``--help`` lists the commands)."""

import argparse
import sys
import time

from . import detect, landmarks
from ..errors import LikenessError
from ..presets import add_choice_arguments


def _progress(fraction, message):
    print(f"[{fraction * 100:5.1f}%] {message}", file=sys.stderr, flush=True)


def cmd_reconstruct(args):
    from ..io.export import write_outputs
    from ..pipeline import reconstruct
    from ..presets import output_config, user_config
    config = user_config(args.preset, correct_lighting=not args.keep_lighting,
                         fit_expression=not args.neutral, face=args.face, frame=args.frame)
    outputs = output_config(args.preset)
    t = time.perf_counter()
    result = reconstruct(args.image, args.landmarks, config=config, progress=_progress)
    written = write_outputs(result, args.out, config=outputs)
    print(f"Reconstructed {args.image} in {time.perf_counter() - t:.2f} s "
          f"(landmark residual {result.residual_px:.2f} px, ||c|| {result.mahalanobis:.2f}).")
    for name, path in written.items():
        print(f"  {name:12s} {path}")
    return 0


def build_parser():
    parser = argparse.ArgumentParser(prog="python -m core", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("reconstruct", help="a textured head from a photo")
    p.add_argument("image", help="the photo (jpg, png, ...) or video (mp4, mov, ...)")
    p.add_argument("--landmarks", help="POINTS.json (or a 68-point .pts) in image pixels")
    p.add_argument("--out", required=True, help="output folder")
    add_choice_arguments(p)                 # --preset, --keep-lighting, --neutral
    p.add_argument("--face", type=int, default=0,
                   help="which face of a photo, by confidence: 0 the most confident "
                        "(default), 1 the next, ...; of a video, which track: 0 the clip's "
                        "subject (python -m core detect lists them)")
    p.add_argument("--frame", type=int, default=None,
                   help="for a video: reconstruct this frame (0-based) instead of the most "
                        "confident, most frontal one")
    p.set_defaults(func=cmd_reconstruct)
    detect.add_parser(sub)          # detect: faces of an image or a video as JSON
    landmarks.add_parser(sub)       # landmarks: the seven points of every face as JSON
    return parser


def main(argv=None):
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except LikenessError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2

