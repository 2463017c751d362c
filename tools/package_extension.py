"""Build the installable extension: one zip per platform, each with OpenCV and the face model.

    .venv/bin/python tools/package_extension.py [--model PATH] [--output-dir dist]
                                                [--wheels-dir wheels]

1. Fetches the wheels that ``blender_manifest.toml`` lists (``wheels = [...]``: the pinned
   ``opencv-python-headless`` abi3 wheel of each platform) into the git-ignored ``wheels/``
   with ``pip download --only-binary=:all: --platform TAG --no-deps NAME==VERSION``; the
   name, version and platform tag are read from each wheel's file name, so the manifest is
   the one place that pins them.  Wheels already there are kept.
2. Runs Blender's own extension tool (``blender_ext.py build --split-platforms``, shipped
   inside the bpy wheel; what ``blender --command extension build`` runs) on the
   repository: ``likeness-<version>-<platform>.zip`` per platform of the manifest, each
   carrying only its own wheel, which Blender installs into its extensions' site-packages
   when the add-on is enabled.  numpy is never bundled (``--no-deps``): Blender's own is
   used.
3. Adds the ICT Face Model Light and its MIT LICENSE as ``models/`` inside every zip, where
   ``core.model.morphable_model`` looks for a bundled copy.  The research-use face data is
   never packaged.

Prints each zip's path and size; fails if one is 100 MB (1e8 bytes) or more.
"""

import argparse
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

#: The Python of the Blender releases the manifest allows (4.2 to 5.0 ship 3.11); the wheels
#: are abi3, so this only tells pip which interpreter to fetch for.
BLENDER_PYTHON = "3.11"
#: Largest zip accepted (bytes).
MAX_ZIP_BYTES = 100_000_000


def extension_tool():
    import bpy  # the wheel carries the tool; only its path is needed
    return (Path(bpy.utils.system_resource("SCRIPTS")) / "addons_core" / "bl_pkg" / "cli"
            / "blender_ext.py")


def manifest_wheels(manifest=ROOT / "blender_manifest.toml"):
    """The manifest's wheels as (path relative to the repository, distribution name, version,
    platform tag), the tag pip is asked for (the last of a compressed tag set such as
    ``manylinux_2_17_x86_64.manylinux2014_x86_64``)."""
    with open(manifest, "rb") as f:
        listed = tomllib.load(f).get("wheels", [])
    wheels = []
    for rel in listed:
        name, version, _python, _abi, platform = Path(rel).name[:-len(".whl")].split("-")
        wheels.append((Path(rel), name.replace("_", "-"), version, platform.split(".")[-1]))
    return wheels


def fetch_wheels(wheels_dir):
    """Download each missing wheel of the manifest into ``wheels_dir`` (the manifest's
    ``./wheels/`` folder unless told otherwise).  Returns their paths."""
    paths = []
    for rel, name, version, platform in manifest_wheels():
        target = wheels_dir / rel.name
        if not target.is_file():
            run = subprocess.run([sys.executable, "-m", "pip", "download", "--quiet",
                                  "--only-binary=:all:", "--platform", platform,
                                  "--python-version", BLENDER_PYTHON, "--no-deps",
                                  f"{name}=={version}", "--dest", str(wheels_dir)],
                                 capture_output=True, text=True)
            if run.returncode != 0 or not target.is_file():
                sys.exit(f"error: could not fetch {target.name} from PyPI (pip download "
                         f"{name}=={version} --platform {platform}):\n{run.stdout}{run.stderr}")
        paths.append(target)
    return paths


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
    wheels_dir = ROOT / "wheels"  # where the manifest's ./wheels/... paths point
    wheels_dir.mkdir(exist_ok=True)
    fetch_wheels(wheels_dir)
    args.output_dir.mkdir(parents=True, exist_ok=True)
    for old in args.output_dir.glob("likeness-*.zip"):
        old.unlink()
    run = subprocess.run([sys.executable, str(extension_tool()), "build", "--split-platforms",
                          "--source-dir", str(ROOT), "--output-dir", str(args.output_dir)],
                         capture_output=True, text=True)
    if run.returncode != 0:
        sys.exit(f"error: Blender's extension tool failed:\n{run.stdout}{run.stderr}")
    archives = sorted(args.output_dir.glob("likeness-*.zip"))
    for archive in archives:
        with zipfile.ZipFile(archive, "a", zipfile.ZIP_DEFLATED) as z:
            z.write(args.model, "models/ict_face_light.npz")
            z.write(licence, "models/LICENSE")
    too_big = []
    for archive in archives:
        size = archive.stat().st_size
        print(f"{archive} ({size / 1e6:.1f} MB)")
        if size >= MAX_ZIP_BYTES:
            too_big.append(archive.name)
    if too_big:
        sys.exit(f"error: {', '.join(too_big)} is {MAX_ZIP_BYTES / 1e6:.0f} MB or more.")
    print("Install the zip of your platform (linux_x64, windows_x64, macos_arm64 for Apple "
          "silicon, macos_x64 for an Intel Mac with Blender 4.2-4.5) with Edit > Preferences > "
          "Get Extensions > Install from Disk.")


if __name__ == "__main__":
    main()
