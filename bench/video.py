"""The frame and the track chosen in each clip of ../shared/data/videos (core.detection.video).

    .venv/bin/python bench/video.py [--stride N] [clips ...]

Prints per clip: frames examined and with a face, the tracks found (each: frames first-last,
faces, median size = box side / shorter frame side, median sharpness, weight), the chosen
track, frame, its probability, size and frontality, and the frame the rule before the tracks
chose (the most confident bin, then the most frontal face, of all faces of the clip), with
the seconds taken.  The reconstruction searches with stride 1 (the default here).
"""

import argparse
import math
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from core.detection.video import VideoConfig, best_frame  # noqa: E402

VIDEOS = ROOT.parent / "shared" / "data" / "videos"


def untracked_choice(result, tie_tolerance):
    """The frame the rule without tracks picks: (confidence bin, frontality, decision,
    earlier frame) over every face of the clip."""
    key = lambda dm: (math.floor(dm[0].score / tie_tolerance + 1e-9), dm[1][0],
                      dm[0].decision, -dm[0].frame)
    return max(zip(result.detections, result.measures), key=key)[0]


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("clips", nargs="*", type=Path)
    p.add_argument("--stride", type=int, default=1)
    args = p.parse_args(argv)
    clips = args.clips or sorted(VIDEOS.glob("*.mp4"))
    config = VideoConfig(stride=args.stride)
    for clip in clips:
        t0 = time.perf_counter()
        r = best_frame(clip, config)
        seconds = time.perf_counter() - t0
        print(f"\n{clip.name}: stride {args.stride}, {r.frames_examined} frames examined, "
              f"{r.frames_with_face} with a face, {len(r.tracks)} track(s), {seconds:.1f} s")
        print(" track  frames        faces  size   sharp  weight  best frame")
        for t in r.tracks[:8]:
            print(f" {t.index:5d}  {t.frames[0]:5d}-{t.frames[1]:<6d} {len(t.detections):5d}  "
                  f"{t.size:.3f}  {t.sharpness:.3f}  {t.weight:7.2f}  {t.best.frame}")
        if len(r.tracks) > 8:
            print(f"   ... {len(r.tracks) - 8} more")
        i = r.detections.index(r.detection)
        front, sharp, size = r.measures[i]
        old = untracked_choice(r, config.tie_tolerance)
        print(f" chosen: track {r.track}, frame {r.frame_index} (p = {r.detection.score:.4f}, "
              f"size {size:.3f}, box {r.detection.box[2]:.0f} px, frontality {front:.3f}, "
              f"sharpness {sharp:.3f}); without tracks: frame {old.frame} "
              f"(p = {old.score:.4f})")


if __name__ == "__main__":
    main()
