"""Peak memory and time of big photos (core.io.images' reduced decoding), in subprocesses.

    .venv/bin/python bench/big_photo.py [--mp 50 150 200] [--runs 3] [--stage read reconstruct]

For each size, a colour JPEG of that many megapixels (3:2) is made in a temporary folder
from the smoke photo eos_lfpw/image_0010.png upscaled to its height (the rest a flat grey),
then each stage runs --runs times in a fresh Python process: ``read`` (core.io.images.
read_image) or ``reconstruct`` (core.pipeline.reconstruct, automatic points).  Prints the
decoded size and the medians of the processes' peak resident memory (ru_maxrss) and of
their wall-clock seconds (the interpreter's start included).
"""

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PHOTO = ROOT.parent / "shared" / "data" / "smoke" / "eos_lfpw" / "image_0010.png"

MAKE = """
import sys, numpy as np, cv2
sys.path.insert(0, {root!r})
from core.io.images import read_image
photo = read_image({photo!r})
h = int(round(({mp} * 1e6 / 1.5) ** 0.5)); w = int(round(1.5 * h))
k = h / photo.shape[0]
canvas = np.full((h, w, 3), 128, np.uint8)
side = min(w, int(round(photo.shape[1] * k)))
canvas[:, :side] = cv2.resize(photo[:, :, ::-1], (side, h), interpolation=cv2.INTER_LINEAR)
ok, buf = cv2.imencode(".jpg", canvas, [cv2.IMWRITE_JPEG_QUALITY, 92])
open({out!r}, "wb").write(buf.tobytes())
"""

RUN = """
import sys, resource, json
sys.path.insert(0, {root!r})
from core.io.images import read_image, decode_scale
if {stage!r} == "read":
    image = read_image({path!r}); size = image.shape[1::-1]
else:
    from core.pipeline import reconstruct
    size = reconstruct({path!r}).image_size
print(json.dumps({{"size": list(size), "scale": decode_scale({path!r}),
                  "rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}}))
"""


def run(code):
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    return json.loads(out.stdout.strip().splitlines()[-1]), time.perf_counter() - t0


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--mp", type=float, nargs="+", default=[50, 150, 200])
    p.add_argument("--runs", type=int, default=3)
    p.add_argument("--stage", nargs="+", choices=("read", "reconstruct"),
                   default=["read", "reconstruct"])
    args = p.parse_args(argv)
    print(" MP     stage        decoded       scale  peak RSS MB  seconds   (medians of "
          f"{args.runs})")
    with tempfile.TemporaryDirectory() as tmp:
        for mp in args.mp:
            path = str(Path(tmp) / f"photo_{mp:g}mp.jpg")
            subprocess.run([sys.executable, "-c", MAKE.format(root=str(ROOT), photo=str(PHOTO),
                                                              mp=mp, out=path)], check=True)
            for stage in args.stage:
                runs = [run(RUN.format(root=str(ROOT), stage=stage, path=path))
                        for _ in range(args.runs)]
                info = runs[0][0]
                rss = statistics.median(r["rss_mb"] for r, _ in runs)
                secs = statistics.median(s for _, s in runs)
                size = "x".join(str(v) for v in info["size"])
                print(f" {mp:5g}  {stage:11s}  {size:12s}  {info['scale']:5d}  {rss:11.0f}  "
                      f"{secs:7.1f}")


if __name__ == "__main__":
    main()
