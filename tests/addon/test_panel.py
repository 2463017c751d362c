"""VIEW3D_PT_likeness draws (with a recording layout: panels are not drawn headless)."""

from types import SimpleNamespace

import bpy


class FakeLayout:
    """Records what a panel draws and checks every property it names exists."""

    def __init__(self, drawn):
        self.drawn = drawn
        self.use_property_split = self.use_property_decorate = False

    def prop(self, data, name, **kwargs):
        assert name in data.bl_rna.properties, name
        self.drawn.append(("prop", name))

    def operator(self, idname, **kwargs):
        assert getattr(bpy.ops, idname.split(".")[0]).__getattr__(idname.split(".")[1])
        self.drawn.append(("operator", idname))

    def label(self, text="", **kwargs):
        self.drawn.append(("label", text))

    def box(self):
        return self

    row = column = box


def test_the_panel_draws_the_inputs_and_the_button(clean):
    cls = bpy.types.VIEW3D_PT_likeness
    drawn = []
    panel = SimpleNamespace(layout=FakeLayout(drawn))
    context = SimpleNamespace(scene=bpy.context.scene, active_object=None)
    cls.draw(panel, context)
    assert drawn == [("prop", "image_path"), ("prop", "face"), ("prop", "landmarks_path"),
                     ("operator", "likeness.find_landmarks"),
                     ("label", "Points: found automatically"),
                     ("label", "Detector: OpenCV proposals + SVM"), ("prop", "preset"),
                     ("prop", "correct_lighting"), ("prop", "fit_expression"),
                     ("operator", "likeness.reconstruct")]
    assert (cls.bl_space_type, cls.bl_region_type, cls.bl_category) == ("VIEW_3D", "UI",
                                                                       "Likeness")


def test_the_panel_shows_the_fit_quality_of_a_likeness_head(clean, scene_module, reconstruction):
    obj = scene_module.build_head(reconstruction)
    drawn = []
    context = SimpleNamespace(scene=bpy.context.scene, active_object=obj)
    bpy.types.VIEW3D_PT_likeness.draw(SimpleNamespace(layout=FakeLayout(drawn)), context)
    labels = [text for kind, text in drawn if kind == "label"]
    assert any("landmark error 0.0 px" in t for t in labels), labels


def test_a_video_gets_its_frame_field(clean):
    """The Video Frame field shows for a video only (Face for both: in a clip it picks the
    person's track); the core gets None for -1 (automatic)."""
    import importlib
    cls = bpy.types.VIEW3D_PT_likeness
    settings = bpy.context.scene.likeness
    props = importlib.import_module(clean.__name__ + ".addon.properties")
    for path, shown in (("clip.mp4", True), ("photo.jpg", False)):
        settings.image_path = path
        drawn = []
        cls.draw(SimpleNamespace(layout=FakeLayout(drawn)),
                 SimpleNamespace(scene=bpy.context.scene, active_object=None))
        assert (("prop", "video_frame") in drawn) == shown
        assert ("prop", "face") in drawn
    settings.image_path = "clip.mp4"
    assert settings.video_frame == -1 and props.chosen_frame(settings) is None
    settings.video_frame = 7
    assert props.chosen_frame(settings) == 7
    settings.image_path = "photo.jpg"
    assert props.chosen_frame(settings) is None


def test_the_panel_says_the_markers_are_used_and_offers_to_remove_them(clean):
    from addon_helpers import SMOKE
    settings = bpy.context.scene.likeness
    settings.image_path = str(SMOKE / "eos_lfpw" / "image_0010.png")
    settings.preset = "fast"
    assert bpy.ops.likeness.find_landmarks() == {"FINISHED"}
    drawn = []
    bpy.types.VIEW3D_PT_likeness.draw(SimpleNamespace(layout=FakeLayout(drawn)),
                                      SimpleNamespace(scene=bpy.context.scene, active_object=None))
    assert ("operator", "likeness.remove_landmarks") in drawn
    assert ("label", "Points: the markers of 'Likeness Landmarks'") in drawn
