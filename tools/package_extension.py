"""Build the installable extension zip, with the face model bundled.

    .venv/bin/python tools/package_extension.py [--model PATH] [--output-dir dist]

Runs Blender's own extension tool (``blender_ext.py build``, shipped inside the bpy wheel;
what ``blender --command extension build`` runs) on the repository, then adds the ICT Face
Model Light and its MIT LICENSE as ``models/`` inside the zip, where
``core.model.morphable_model`` looks for a bundled copy.  The research-use face data is never
packaged.  Prints the zip's path and size.
"""

import argparse
import subprocess
import sys
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


def extension_tool():
    import bpy  # the wheel carries the tool; only its path is needed
    return (Path(bpy.utils.system_resource("SCRIPTS")) / "addons_core" / "bl_pkg" / "cli"
            / "blender_ext.py")


def main():
    from core.model.morphable_model import DEFAULT_MODEL_PATH
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", type=Path, default=DEFAULT_MODEL_PATH)
    ap.add_argument("--output-dir", type=Path, default=ROOT / "dist")
    args = ap.parse_args()
    licence = args.model.parent / "LICENSE"
    for needed in (args.model, licence):
        if not needed.is_file():
            sys.exit(f"error: {needed} is missing: the model and its LICENSE travel together.")
    args.output_dir.mkdir(parents=True, exist_ok=True)
    for old in args.output_dir.glob("likeness-*.zip"):
        old.unlink()
    run = subprocess.run([sys.executable, str(extension_tool()), "build", "--source-dir",
                          str(ROOT), "--output-dir", str(args.output_dir)],
                         capture_output=True, text=True)
    if run.returncode != 0:
        sys.exit(f"error: Blender's extension tool failed:\n{run.stdout}{run.stderr}")
    (archive,) = args.output_dir.glob("likeness-*.zip")
    with zipfile.ZipFile(archive, "a", zipfile.ZIP_DEFLATED) as z:
        z.write(args.model, "models/ict_face_light.npz")
        z.write(licence, "models/LICENSE")
    print(f"{archive} ({archive.stat().st_size / 1e6:.1f} MB): install it in Blender with "
          "Edit > Preferences > Get Extensions > Install from Disk.")


if __name__ == "__main__":
    main()
