"""Run by tests/addon/test_package.py in a subprocess: the built zip as a user meets it.

    BLENDER_USER_RESOURCES=TMP/user python installed_extension.py ZIP PHOTO CLIP FRAME

Hides the development environment's own ``cv2`` (an import hook refuses the copy in this
Python's site-packages), checks that ``import cv2`` then fails, installs ZIP from disk into the
user folder (``bpy.ops.extensions.package_install_files``, as Edit > Preferences > Get
Extensions > Install from Disk does), enables it, and runs Find Landmarks and Reconstruct
Face on PHOTO and on frame FRAME of CLIP.  Prints one JSON line (``RESULT {...}``) with where
``cv2``, the add-on and the model came from and what the operators made.  Not a test module
(pytest does not collect it).
"""

import importlib.abc
import importlib.machinery
import json
import os
import sys
import sysconfig

HIDDEN = os.path.realpath(sysconfig.get_paths()["purelib"])  # the venv's site-packages


class HideDevelopmentOpenCV(importlib.abc.MetaPathFinder):
    """``cv2`` and its submodules are looked up everywhere but in HIDDEN."""

    def find_spec(self, name, path=None, target=None):
        if name != "cv2" and not name.startswith("cv2."):
            return None
        search = [p for p in (path if path is not None else sys.path)
                  if not os.path.realpath(p or ".").startswith(HIDDEN)]
        spec = importlib.machinery.PathFinder.find_spec(name, search, target)
        if spec is None:
            raise ModuleNotFoundError(f"No module named {name!r} outside {HIDDEN}", name=name)
        return spec


def main(archive, photo, clip, frame):
    sys.meta_path.insert(0, HideDevelopmentOpenCV())
    try:
        import cv2  # noqa: F401
        raise SystemExit(f"the development cv2 is still importable: {cv2.__file__}")
    except ImportError:
        pass

    import bpy
    bpy.context.preferences.use_preferences_save = False
    done = bpy.ops.extensions.package_install_files(filepath=archive, repo="user_default",
                                                    enable_on_install=True)
    assert done == {"FINISHED"}, done
    package = "bl_ext.user_default.likeness"
    assert package in bpy.context.preferences.addons, list(bpy.context.preferences.addons.keys())
    addon = sys.modules[package]
    import cv2
    images = sys.modules[package + ".addon.images"]
    model = sys.modules[package + ".core.model.morphable_model"].load_model()
    detection = sys.modules[package + ".core.detection.detection"]
    proposals = detection.load_detector().proposals(detection.DetectionConfig())
    from types import SimpleNamespace
    labels = []

    class Layout:  # records the panel's labels (panels are not drawn headless)
        use_property_split = use_property_decorate = False

        def label(self, text="", **kwargs):
            labels.append(text)

        def row(self):
            return self

        box = row

        def __getattr__(self, name):
            return lambda *args, **kwargs: None

    settings = bpy.context.scene.likeness
    settings.preset = "fast"
    runs = []
    for path, video_frame in ((photo, -1), (clip, int(frame))):
        settings.image_path = path
        settings.video_frame = video_frame
        landmarks = bpy.ops.likeness.find_landmarks()
        rig = bpy.context.view_layer.objects.active
        head = bpy.ops.likeness.reconstruct()
        obj = bpy.context.view_layer.objects.active
        runs.append({"path": path, "find_landmarks": sorted(landmarks),
                     "markers": len([c for c in rig.children if "likeness_point" in c]),
                     "candidates": sorted(c.name for c in rig.children if "likeness_point" not in c), "reconstruct": sorted(head),
                     "head": obj.name, "vertices": len(obj.data.vertices),
                     "residual_px": obj["likeness_residual_px"],
                     "frame": obj.get("likeness_frame", -1)})
    bpy.types.VIEW3D_PT_likeness.draw(SimpleNamespace(layout=Layout()),
                                      SimpleNamespace(scene=bpy.context.scene,
                                                      active_object=None))
    print("RESULT " + json.dumps({
        "cv2": cv2.__file__, "cv2_version": cv2.__version__, "addon": addon.__file__,
        "have_opencv": images.have_opencv(), "proposals": proposals, "model": str(model.path),
        "numpy": sys.modules["numpy"].__file__, "labels": labels, "runs": runs}))


if __name__ == "__main__":
    main(*sys.argv[1:5])
