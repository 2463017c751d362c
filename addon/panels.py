"""``VIEW3D_PT_likeness``: the sidebar panel (N panel, tab "Likeness") of the 3D viewport.

It says which points a reconstruction will fit and which face detector runs: OpenCV's
proposals scored by the SVM (the default, with the wheel the extension carries), or the
pure-numpy HOG proposals where OpenCV cannot be imported (weaker, and no video).
"""

import bpy

from . import images, markers, properties
from .operators import (LIKENESS_OT_find_landmarks, LIKENESS_OT_reconstruct,
                        LIKENESS_OT_remove_landmarks)

__all__ = ["VIEW3D_PT_likeness"]


class VIEW3D_PT_likeness(bpy.types.Panel):
    bl_label = "Likeness"
    bl_space_type = 'VIEW_3D'
    bl_region_type = 'UI'
    bl_category = "Likeness"

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        settings = context.scene.likeness
        layout.prop(settings, "image_path")
        if properties.is_video(settings.image_path):
            layout.prop(settings, "video_frame")
        layout.prop(settings, "face")
        layout.prop(settings, "landmarks_path")
        rig = (markers.find_rig(context.scene, properties.abspath(settings.image_path),
                                properties.chosen_frame(settings))
               if settings.image_path else None)
        row = layout.row()
        row.operator(LIKENESS_OT_find_landmarks.bl_idname, icon='EMPTY_DATA')
        if rig is not None:
            row.operator(LIKENESS_OT_remove_landmarks.bl_idname, text="", icon='X')
            layout.label(text=f"Points: the markers of {rig.name!r}", icon='CHECKMARK')
            candidates = markers.candidates_of(rig)
            if candidates is not None:
                layout.prop(candidates, "hide_viewport", text="Show Candidates",
                            invert_checkbox=True)
        elif settings.landmarks_path:
            layout.label(text="Points: the landmarks file", icon='FILE')
        else:
            layout.label(text="Points: found automatically", icon='VIEWZOOM')
        if images.have_opencv():
            layout.label(text="Detector: OpenCV proposals + SVM", icon='CHECKMARK')
        else:
            layout.label(text="Detector: numpy only (no OpenCV: weaker, no video)",
                         icon='ERROR')
        layout.prop(settings, "preset")
        layout.prop(settings, "correct_lighting")
        layout.prop(settings, "fit_expression")
        layout.operator(LIKENESS_OT_reconstruct.bl_idname, icon='USER')

        obj = context.active_object
        if obj is not None and "likeness_residual_px" in obj:
            box = layout.box()
            box.label(text=f"{obj.name}: landmark error {obj['likeness_residual_px']:.1f} px")
            box.label(text=f"Identity distance {obj['likeness_mahalanobis']:.2f}")


classes = (VIEW3D_PT_likeness,)
register, unregister = bpy.utils.register_classes_factory(classes)
