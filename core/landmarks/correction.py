"""The found points moved to dlib's (iBUG 300-W) convention at run time: an option, off by default.

The corner stages, the descent and the corner network learned faces68's annotation with
``core.training.corner_data.FACES68_OFFSET`` added and the inner eye corners moved 0.80% of
the eye distance inwards (``LEARNED``, the same numbers as
``core.training.convention.FACES68_FROM_IBUG``), so their points follow faces68's annotators
elsewhere.  ``FACES68_MINUS_DLIB`` (68, 2) is faces68's annotation (with ``FACES68_OFFSET``)
minus the points of dlib's 68-point shape predictor (trained on iBUG 300-W) on faces68's fit
people, per iBUG point, in the face's eye frame (x along the line from the subject's right
outer eye corner to the left one, y down the face, units of that outer-eye-corner distance),
made mirror-symmetric; measured by ``python -m core.training.convention --against-dlib``
(``MEASURED_AGAINST_DLIB`` records the run).

A correction (``CORRECTIONS``, ``CornerConfig.correction``) moves chosen points by minus
``FACES68_MINUS_DLIB - LEARNED`` (``core.landmarks.descent.to_convention``, the eye frame of
the points themselves), so that they follow dlib's convention there:

- "none": no move (the default);
- "dlib-seven": the six corners and the nose tip;
- "dlib-corners": the six corners;
- "dlib-inner": all 51 inner points (``POINTS``);
- "dlib-others": the 44 inner points other than the seven named ones (brows, nose bridge and
  nostrils, lids, lips): the points the fit reads beside the seven.

The outline (the 17 jaw points) is never moved.  Points in crop or image px; the move
commutes with any similarity transform.
"""

from dataclasses import replace

import numpy as np

from .descent import to_convention
from .points import IBUG68, NAMES, POINTS

__all__ = ["CORRECTIONS", "CONVENTION_NAMES", "FACES68_MINUS_DLIB", "LEARNED",
           "MEASURED_AGAINST_DLIB", "correction_offsets", "corrected", "corrected_result"]

#: faces68's annotation (FACES68_OFFSET added) minus dlib's points, (68, 2) iBUG order,
#: eye-frame units, mirror-symmetric (``MEASURED_AGAINST_DLIB``).
FACES68_MINUS_DLIB = np.array([
    (-0.0328, +0.0048), (-0.0279, +0.0136), (-0.0121, -0.0001), (-0.0134, -0.0167),
    (-0.0240, +0.0025), (-0.0255, +0.0075), (-0.0510, -0.0181), (-0.0591, -0.0260),
    (+0.0000, +0.0097), (+0.0591, -0.0260), (+0.0510, -0.0181), (+0.0255, +0.0075),
    (+0.0240, +0.0025), (+0.0134, -0.0167), (+0.0121, -0.0001), (+0.0279, +0.0136),
    (+0.0328, +0.0048), (-0.0162, -0.0304), (-0.0129, -0.0085), (-0.0233, -0.0006),
    (-0.0513, -0.0085), (-0.0807, -0.0349), (+0.0807, -0.0349), (+0.0513, -0.0085),
    (+0.0233, -0.0006), (+0.0129, -0.0085), (+0.0162, -0.0304), (+0.0000, +0.0425),
    (+0.0000, +0.0596), (+0.0000, +0.0682), (+0.0000, +0.0501), (+0.0204, +0.0320),
    (+0.0037, +0.0194), (+0.0000, +0.0136), (-0.0037, +0.0194), (-0.0204, +0.0320),
    (-0.0176, -0.0085), (-0.0209, +0.0049), (-0.0167, +0.0067), (-0.0096, -0.0043),
    (-0.0051, +0.0030), (-0.0161, +0.0017), (+0.0096, -0.0043), (+0.0167, +0.0067),
    (+0.0209, +0.0049), (+0.0176, -0.0085), (+0.0161, +0.0017), (+0.0051, +0.0030),
    (+0.0026, +0.0137), (-0.0043, +0.0153), (+0.0135, +0.0072), (+0.0000, +0.0011),
    (-0.0135, +0.0072), (+0.0043, +0.0153), (-0.0026, +0.0137), (-0.0052, +0.0019),
    (+0.0125, +0.0082), (+0.0000, +0.0086), (-0.0125, +0.0082), (+0.0052, +0.0019),
    (-0.0268, +0.0084), (-0.0067, +0.0128), (+0.0000, +0.0035), (+0.0067, +0.0128),
    (+0.0268, +0.0084), (+0.0036, +0.0118), (+0.0000, +0.0104), (-0.0036, +0.0118)])

#: The run ``FACES68_MINUS_DLIB`` comes from.
MEASURED_AGAINST_DLIB = {
    "command": "python -m core.training.convention --against-dlib --every 1",
    "date": "2026-12-25",
    "faces": "faces68 fit people (core.training.cnn.fit_records): 2,337 faces of 192 people; "
             "2,236 kept (dlib's detector missed 58, 43 failed: median point over 0.10)",
    "reference": "dlib 20.0.1 (dlib-bin), face_recognition_models 0.3.0's 68-point predictor, "
                 "on its detector's box (upsampled once)",
    "standard error": "by resampling people (2,000 rounds): 0.04-0.18% of the eye distance "
                      "per component",
}

#: What the shipped weights' training already moved (the inner eye corners 0.80% inwards),
#: (68, 2) eye-frame units: equal to core.training.convention.FACES68_FROM_IBUG.
LEARNED = np.zeros((68, 2))
LEARNED[39], LEARNED[42] = (-0.0080, 0.0), (+0.0080, 0.0)

#: The corrections: name -> the iBUG points it moves.
CORRECTIONS = {
    "none": (),
    "dlib-seven": tuple(IBUG68[n] for n in NAMES),
    "dlib-corners": tuple(IBUG68[n] for n in NAMES[:6]),
    "dlib-inner": POINTS,
    "dlib-others": POINTS[len(NAMES):],
}

#: The convention the points follow after each correction (for metadata).
CONVENTION_NAMES = {"none": "ibug68-300w", "dlib-seven": "ibug68-dlib-seven",
                    "dlib-corners": "ibug68-dlib-corners", "dlib-inner": "ibug68-dlib-inner",
                    "dlib-others": "ibug68-dlib-others"}


def correction_offsets(name):
    """(51, 2) eye-frame offsets in ``POINTS`` order that ``corrected`` takes away: zero
    except at the correction's points, ``FACES68_MINUS_DLIB - LEARNED`` there."""
    moved = set(CORRECTIONS[name])
    out = np.zeros((len(POINTS), 2))
    for j, i in enumerate(POINTS):
        if i in moved:
            out[j] = FACES68_MINUS_DLIB[i] - LEARNED[i]
    return out


def corrected(points, name, keep=()):
    """The 51 inner points (..., 51, 2) px (``POINTS`` order) moved by correction ``name``;
    rows ``keep`` (positions in ``POINTS``) stay where they are."""
    offsets = correction_offsets(name)
    offsets[list(keep)] = 0.0
    if not offsets.any():
        return np.asarray(points, np.float64)
    return to_convention(points, offsets)


def corrected_result(crop, found, name, keep_nose=False):
    """A CornerResult of ``crop`` (a FaceCrop) with its inner points moved by correction
    ``name`` in ``descent.positions``, ``points`` and ``points_original`` alike (the outline
    as it was; the nose tip too with ``keep_nose``)."""
    if name == "none":
        return found
    positions = corrected(found.descent.positions, name, (6,) if keep_nose else ())
    points = positions[:len(NAMES)]
    return replace(found, points=points, points_original=crop.to_original(points),
                   descent=replace(found.descent, positions=positions))
