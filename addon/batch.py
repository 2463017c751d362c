"""Batch reconstruction without the UI: a photo in, a .blend (and the core's files) out.

Both ways run the same code:

    .venv/bin/python addon/batch.py --input photo.jpg [--landmarks points.json] \\
        --output head.blend [--glb] [--fbx] [--export-dir DIR] \\
        [--preset fast|balanced|quality] [--keep-lighting] [--neutral] [--model ict_face_light.npz]
    blender -b --python addon/batch.py -- <the same arguments>

(the first through the ``bpy`` wheel, the second in a user's Blender 4.2+, where the
arguments follow ``--``).  The .blend holds the "Likeness Head" object (metres, z up,
facing -y, textures packed into the file); ``--glb`` / ``--fbx`` write the same object
beside it as head.glb / head.fbx through Blender's own exporters (for game engines: the
ARKit shape keys become morph targets / blend shapes, at the fitted weights);
``--export-dir`` also writes head.obj/.mtl, the texture PNGs, preview.png and result.json
from the same reconstruction (``core.io.export``; it needs OpenCV, while the photo itself is
decoded by Blender when OpenCV is missing).
Progress is printed, as timers do not run in background mode.

``--input`` may also be a folder: every photo and video in it (sorted by name) becomes
``--output``/<name>.blend (``--output`` is then a folder), with ``--export-dir``/<name>/
and, when ``--landmarks`` is a folder too, the points of its <name>.json or <name>.pts
where there is one; a photo that fails is reported and the rest go on, and a summary line
ends the run (with ``--export-dir``, also overview.png there: every preview, or that the
photo failed, with its name).

Exit codes: 0 done, 2 a Likeness error (one line on stderr saying what to do; for a folder:
some photo failed so), 1 a bug (with its traceback).
"""

import argparse
import importlib
import importlib.util
import sys
import traceback
from pathlib import Path

#: The name the repository is imported under (as the package Blender would enable).
PACKAGE = "likeness"
ROOT = Path(__file__).resolve().parent.parent


def import_package():
    """Import the repository that holds this script as the package ``likeness``.

    The add-on's modules use relative imports (``from ..core import ...``), so the
    repository root is loaded as a package from its ``__init__.py``; this script's own
    folder is taken off ``sys.path`` so that ``addon/*.py`` never shadow other modules.
    """
    here = Path(__file__).resolve().parent
    sys.path[:] = [p for p in sys.path if p and Path(p).resolve() != here]
    if PACKAGE not in sys.modules:
        spec = importlib.util.spec_from_file_location(
            PACKAGE, ROOT / "__init__.py", submodule_search_locations=[str(ROOT)])
        module = importlib.util.module_from_spec(spec)
        sys.modules[PACKAGE] = module
        try:
            spec.loader.exec_module(module)
        except BaseException:
            del sys.modules[PACKAGE]
            raise
    return sys.modules[PACKAGE]


def script_arguments(argv):
    """The script's own arguments: after ``--`` when Blender runs it, else after argv[0]."""
    return argv[argv.index("--") + 1:] if "--" in argv else argv[1:]


def build_parser():
    parser = argparse.ArgumentParser(
        prog="addon/batch.py", description="Reconstruct a textured 3D head into a .blend.",
        epilog="In Blender: blender -b --python addon/batch.py -- --input ... --output ...")
    parser.add_argument("--input", required=True,
                        help="the photo (jpg, png, ...) or video, or a folder of them")
    parser.add_argument("--landmarks", help="POINTS.json (or a 68-point .pts) in image pixels; "
                                            "omitted: detect them automatically")
    parser.add_argument("--output", required=True,
                        help="the .blend file to write (a folder for a folder of photos)")
    parser.add_argument("--export-dir", help="also write head.obj, textures, preview.png and "
                                             "result.json here")
    parser.add_argument("--glb", action="store_true",
                        help="also write the head as glTF binary beside the .blend (<name>.glb: "
                             "mesh, textures, the 53 ARKit shape keys as morph targets, weighted "
                             "as fitted), for game engines and the web")
    parser.add_argument("--fbx", action="store_true",
                        help="also write it as FBX beside the .blend (<name>.fbx, textures "
                             "embedded, shape keys as blend shapes)")
    # --preset, --keep-lighting, --neutral: the choices every command line shares.
    importlib.import_module(f"{import_package().__name__}.core.presets").add_choice_arguments(
        parser)
    parser.add_argument("--model", help="the face model .npz (default: LIKENESS_MODEL, then the "
                                        "add-on preference, the copy bundled with the "
                                        "extension, ../shared/models/ict-face-light/"
                                        "ict_face_light.npz)")
    return parser


def folder_jobs(args):
    """For ``--input`` a folder: (photo, landmarks or None, .blend, export dir or None) per
    photo or video in it, sorted by name."""
    core_io = importlib.import_module(f"{PACKAGE}.core.io.images")
    video = importlib.import_module(f"{PACKAGE}.core.detection.video")
    errors = importlib.import_module(f"{PACKAGE}.core.errors")
    folder, out = Path(args.input), Path(args.output)
    if out.suffix.lower() == ".blend":
        raise errors.InvalidInput(f"--input {folder} is a folder: --output must be a folder "
                                  f"for the .blend files, not {out.name}.")
    marks = Path(args.landmarks) if args.landmarks else None
    if marks is not None and not marks.is_dir():
        raise errors.InvalidInput("--input is a folder: --landmarks must be a folder of "
                                  "<photo name>.json / .pts files, or left out.")
    suffixes = set(core_io.IMAGE_SUFFIXES) | set(video.VIDEO_SUFFIXES)
    photos = sorted(p for p in folder.iterdir() if p.suffix.lower() in suffixes)
    if not photos:
        raise errors.InvalidInput(f"{folder} holds no photo or video "
                                  f"({', '.join(sorted(suffixes))}).")
    jobs = []
    for photo in photos:
        given = None
        if marks is not None:
            candidates = (marks / f"{photo.stem}.json", marks / f"{photo.stem}.pts")
            given = next((str(m) for m in candidates if m.is_file()), None)
        export = str(Path(args.export_dir) / photo.stem) if args.export_dir else None
        jobs.append((str(photo), given, out / f"{photo.stem}.blend", export))
    return jobs


def _addon_enabled(module):
    """True when the Blender add-on ``module`` (a bundled exporter) is enabled."""
    import addon_utils
    return bool(addon_utils.check(module)[1])


def run(args):
    """Reconstruct, build the scene, save, export.

    Returns (name -> path of everything written, the Reconstruction)."""
    import_package()
    import bpy
    jobs = importlib.import_module(f"{PACKAGE}.addon.jobs")
    images = importlib.import_module(f"{PACKAGE}.addon.images")
    scene = importlib.import_module(f"{PACKAGE}.addon.scene")
    export = importlib.import_module(f"{PACKAGE}.core.io.export")
    errors = importlib.import_module(f"{PACKAGE}.core.errors")

    output = Path(args.output).resolve()
    if output.suffix.lower() != ".blend":
        raise errors.InvalidInput(f"--output must name a .blend file; got {args.output}.")

    for flag, module, label in (("glb", "io_scene_gltf2", "glTF"), ("fbx", "io_scene_fbx", "FBX")):
        if getattr(args, flag) and not _addon_enabled(module):
            raise errors.InvalidInput(f"--{flag} needs Blender's {label} exporter, which is not "
                                      f"enabled here ({module}): enable it in Edit > Preferences "
                                      f"> Add-ons, or leave --{flag} out.")
    if args.export_dir and not images.have_opencv():
        raise errors.InvalidInput("--export-dir writes PNG files with OpenCV, which this Python "
                                  "lacks: install opencv-python-headless or leave it out.")
    job = jobs.ReconstructionJob(image=images.photo_for_core(args.input), source=args.input,
                                 landmarks=args.landmarks, preset=args.preset,
                                 correct_lighting=not args.keep_lighting,
                                 fit_expression=not args.neutral, model_path=args.model)
    result = job.run(jobs.print_progress)

    bpy.ops.wm.read_homefile(use_empty=True)  # no default cube, camera or light; prefs kept
    obj = scene.build_head(result, bpy.context.scene.collection)
    bpy.context.view_layer.objects.active = obj
    obj.select_set(True)
    output.parent.mkdir(parents=True, exist_ok=True)
    bpy.ops.wm.save_as_mainfile(filepath=str(output), check_existing=False)
    written = {"blend": output}
    if args.glb:
        written["glb"] = output.with_suffix(".glb")
        bpy.ops.export_scene.gltf(filepath=str(written["glb"]), export_format='GLB',
                                  use_selection=True, export_morph=True,
                                  export_morph_normal=False, export_apply=False)
    if args.fbx:
        written["fbx"] = output.with_suffix(".fbx")
        made = []
        try:                       # the exported object keeps the head's name
            obj.name = f"{obj.name} (all parts)"
            copy = scene.visible_copy(obj, bpy.context.scene.collection, made)
            copy.name = scene.OBJECT_NAME
            obj.select_set(False)
            copy.select_set(True)
            bpy.ops.export_scene.fbx(filepath=str(written["fbx"]), use_selection=True,
                                     object_types={'MESH'}, use_mesh_modifiers=False,
                                     path_mode='COPY', embed_textures=True)
        finally:
            scene.remove_blocks(made)
            obj.name = scene.OBJECT_NAME
    if args.export_dir:
        presets = importlib.import_module(f"{PACKAGE}.core.presets")
        written.update(export.write_outputs(result, args.export_dir,
                                            config=presets.output_config(args.preset)))
    return written, result


def main(argv=None):
    args = build_parser().parse_args(script_arguments(sys.argv if argv is None else argv))
    try:
        import_package()
        errors = importlib.import_module(f"{PACKAGE}.core.errors")
    except ImportError as exc:
        print(f"likeness: error: cannot import the add-on from {ROOT} ({exc}); run this "
              "script through the bpy wheel (.venv/bin/python) or Blender 4.2+.",
              file=sys.stderr)
        return 2
    if Path(args.input).is_dir():
        return _run_folder(args, errors)
    return _run_one(args, errors)


def _run_one(args, errors):
    """One photo: 0 done, 2 a Likeness error (reported), 1 a bug (traceback printed)."""
    return _run_reported(args, errors)[0]


def _run_reported(args, errors):
    """One photo: (exit code as ``_run_one``, a line saying how it went, the files written)."""
    try:
        written, result = run(args)
    except errors.LikenessError as exc:
        print(f"likeness: error: {exc}", file=sys.stderr)
        return 2, f"failed: {exc}", {}
    except Exception:
        traceback.print_exc()
        print("likeness: this is a bug; please report it with the traceback above.",
              file=sys.stderr)
        return 1, "failed on a bug (see the log)", {}
    print(f"likeness: reconstructed {args.input}: {len(result.vertices)} vertices, landmark "
          f"error {result.residual_px:.2f} px, ||c|| {result.mahalanobis:.2f}")
    for name, path in written.items():
        print(f"  {name:14s} {path}")
    return 0, f"landmark error {result.residual_px:.1f} px", written


def _run_folder(args, errors):
    """Every photo of the folder in turn; the worst exit code of them (1 before 2 before 0).
    With ``--export-dir``, overview.png there shows every photo's preview (or that it
    failed) with its name, to look the run over at a glance."""
    try:
        jobs = folder_jobs(args)
    except errors.LikenessError as exc:
        print(f"likeness: error: {exc}", file=sys.stderr)
        return 2
    codes, failed, tiles = [], [], []
    for photo, given, blend, export in jobs:
        one = argparse.Namespace(**{**vars(args), "input": photo, "landmarks": given,
                                    "output": str(blend), "export_dir": export})
        print(f"likeness: {len(codes) + 1} of {len(jobs)}: {photo}", flush=True)
        code, how, written = _run_reported(one, errors)
        codes.append(code)
        if code:
            failed.append(Path(photo).name)
        tiles.append((written.get("preview"), f"{Path(photo).name}: {how}"))
    done = codes.count(0)
    print(f"likeness: {done} of {len(jobs)} reconstructed into {args.output}"
          + (f"; failed: {', '.join(failed)}" if failed else ""))
    if args.export_dir:
        core_io = importlib.import_module(f"{PACKAGE}.core.io.images")
        export = importlib.import_module(f"{PACKAGE}.core.io.export")
        sheet = Path(args.export_dir) / "overview.png"
        sheet.parent.mkdir(parents=True, exist_ok=True)
        core_io.write_image(sheet, export.contact_sheet(
            [(None if p is None else core_io.read_image(p), text) for p, text in tiles]))
        print(f"likeness: every result at a glance: {sheet}")
    return 1 if 1 in codes else (2 if failed else 0)


if __name__ == "__main__":
    sys.exit(main())
