"""The one value that crosses from the core to Blender and to files (STYLE.md, habit 2)."""

from dataclasses import dataclass, field

import numpy as np

from .model.camera import Pose

__all__ = ["Reconstruction"]


@dataclass(frozen=True, eq=False)
class Reconstruction:
    """A textured head fitted to one image.

    Geometry is in metres, model axes (y up, the face looks along +z, +x is the subject's
    left); the add-on converts to Blender axes in one place.

    vertices (N,3) float32 m; face_corners (C,) int32 vertex index per face corner;
    face_sizes (F,) int8 (3 or 4); face_material (F,) int8 into material_names;
    uv (T,2) float32 (UDIM-like: material tiles side by side in u, v up);
    face_corner_uv (C,) int32; textures: material name -> (H,W,3) uint8 RGB image for that
    material's tile (tile origin at u = floor(u)); material_colors: name -> (r,g,b) in [0,1]
    for materials without an image; expression_names (E,), expression_deltas (E,N,3)
    float32 m (shape keys over the fitted identity); landmarks: name -> [x,y] image px of
    the named points (those the fit used when given; all seven when found automatically,
    where the fit also used the face's other inner points); landmark_vertices: name ->
    vertex index; pose: the camera of the fit (model cm -> image px); identity (K,),
    expression (E,) weights, the expression fitted to the photo (zero where none was;
    ``posed_vertices``: the head as the photo shows it); image_size (w, h); residual_px:
    RMS reprojection error of the points fitted to; mahalanobis: ||c|| of the identity coefficients (the paper's confidence measure, Section 4); timings: stage -> seconds;
    source: the input file; frame: the chosen video frame (-1 for a photo); track: the
    chosen face's track in the clip (``core.detection.video``: 0 = the clip's subject; -1 for
    a photo); image_scale: photo px per px of the decoded image (1; 2, 4 or 8 for a photo
    beyond ``core.io.images.MAX_PIXELS``, decoded reduced): image_size, landmarks, pose and
    fit_points are in decoded px (photo px = image_scale x decoded px + (image_scale - 1) / 2);
    detection_box (x, y, w, h) px, detection_score (probability) and detection_angle (degrees
    the box is turned about its centre, the head's roll; ``core.detection``) when the face
    was found automatically (None when the landmarks were given); fit_points (n, 2) image px and
    fit_vertices (n,) model vertices: what the shape was fitted to when that was more than
    the named landmarks (the 51 automatic points of ``core.landmarks.points.POINTS``; else None);
    fit_outline (17, 2) image px and fit_outline_vertices (17,): the face's outline the point
    fit read (``core.landmarks.points.OUTLINE`` order) and the model vertices its points were
    matched to at the end (the default fit: the model's fixed outline vertices; None when no
    outline was fitted);
    lighting: the ``core.texture.illumination.Lighting`` estimated on the face and divided out of
    the textures (None when the correction was off or found too little skin);
    synthesis: the ``core.fitting.synthesis.SynthesisFit`` of the analysis-by-synthesis
    stage (its light, albedo and costs; None when the stage did not run);
    segmentation: the photo's ``core.texture.segmentation.Segmentation`` the texture was
    taken with (which pixels are the person's; None when segmentation was off or the photo
    blank), for pictures of it (``core.io.preview.render_segmentation``).
    """

    vertices: np.ndarray
    face_corners: np.ndarray
    face_sizes: np.ndarray
    face_material: np.ndarray
    material_names: tuple
    uv: np.ndarray
    face_corner_uv: np.ndarray
    textures: dict
    material_colors: dict
    expression_names: tuple
    expression_deltas: np.ndarray
    landmarks: dict
    landmark_vertices: dict
    pose: Pose
    identity: np.ndarray
    expression: np.ndarray
    image_size: tuple
    residual_px: float
    mahalanobis: float
    timings: dict = field(default_factory=dict)
    source: str = ""
    frame: int = -1
    track: int = -1
    image_scale: int = 1
    detection_box: tuple = None
    detection_score: float = None
    detection_angle: float = None
    fit_points: np.ndarray = None
    fit_vertices: np.ndarray = None
    fit_outline: np.ndarray = None
    fit_outline_vertices: np.ndarray = None
    lighting: object = None
    synthesis: object = None
    segmentation: object = None

    def posed_vertices(self):
        """(N,3) float32 m: the fitted identity with the fitted expression applied (what
        the photo shows; ``vertices`` is the neutral face)."""
        e = np.asarray(self.expression, np.float32)
        if not e.any():
            return self.vertices
        return self.vertices + np.tensordot(e, self.expression_deltas, 1).astype(np.float32)

    def summary(self):
        """JSON-ready dict of everything but the big arrays (the result.json of the CLI)."""
        return {
            "format_version": 1,
            "units": "m",
            "axes": "y up, face looks along +z, +x is the subject's left",
            "source": self.source,
            "frame": self.frame,
            "track": self.track,
            "image_scale": self.image_scale,
            "detection": (None if self.detection_box is None else
                          {"box": list(self.detection_box), "score": self.detection_score,
                           "angle": self.detection_angle}),
            "image_size": list(self.image_size),
            "landmarks": {k: [float(a) for a in v] for k, v in self.landmarks.items()},
            "landmark_vertices": dict(self.landmark_vertices),
            "fit_points": (None if self.fit_points is None else
                           {"points": np.round(self.fit_points, 2).tolist(),
                            "vertices": [int(v) for v in self.fit_vertices]}),
            "fit_outline": (None if self.fit_outline is None else
                            {"points": np.round(self.fit_outline, 2).tolist(),
                             "vertices": [int(v) for v in self.fit_outline_vertices]}),
            "pose": self.pose.to_dict(),
            "lighting": None if self.lighting is None else self.lighting.to_dict(),
            "coefficients": {"identity": [float(c) for c in self.identity],
                             "expression": dict(zip(self.expression_names,
                                                    (float(e) for e in self.expression)))},
            "residual_px": float(self.residual_px),
            "mahalanobis": float(self.mahalanobis),
            "vertex_count": int(len(self.vertices)),
            "face_count": int(len(self.face_sizes)),
            "timings": {k: round(float(v), 4) for k, v in self.timings.items()},
        }
