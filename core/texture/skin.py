"""Where the texture's skin is, and the skin check (``core.texture.extraction``).

The areas are masks of points (n,3) on the model's mean head, cm, model axes (y up, +z
front): the cheeks and nose, what the light is fitted on, what should be skin on every face,
the ears, and how far the back of the head lies in the hair.  The skin check compares
colours' chromaticity (log R/G, log B/G of sRGB 0..255: independent of how bright the light
is) with the coolest of the face's cheeks and nose.
"""

import numpy as np

from .photo import _smoothstep


def _skin_area(points, model):
    """Mask of mean-shape points (n,3) on the cheeks and nose: between eye and mouth height,
    within the outer eye corners, excluding the eyes themselves."""
    lv = model.landmark_vertices
    mean = model.mean
    eye_y = mean[[lv["right_eye_outer"], lv["left_eye_outer"]], 1].mean()
    mouth_y = mean[[lv["mouth_right"], lv["mouth_left"]], 1].mean()
    half = abs(mean[lv["left_eye_outer"], 0])
    x, y = points[:, 0], points[:, 1]
    return (y < eye_y - 0.25 * (eye_y - mouth_y)) & (y > mouth_y + 0.2 * (eye_y - mouth_y)) \
        & (np.abs(x) < 1.05 * half) & (points[:, 2] > mean[:, 2].max() - 6.0)


def _lighting_area(points, model):
    """Mask of mean-shape points (n,3) whose colour is skin on most faces, where a point and
    its mirror image are most alike: the cheeks and nose of ``_skin_area``, the forehead
    between the brows and the hairline, and the chin (the light is fitted on their pairs)."""
    lv = model.landmarks68
    mean = model.mean
    brow_y = mean[lv[17:27], 1].max()
    chin_y, lip_y = mean[lv[8], 1], mean[lv[57], 1]
    half_brow = abs(mean[lv[19], 0])
    half_mouth = abs(mean[lv[54], 0])
    x, y = points[:, 0], points[:, 1]
    forehead = (y > brow_y + 0.7) & (y < brow_y + 3.5) & (np.abs(x) < 1.05 * half_brow)
    chin = (y < lip_y - 0.8) & (y > chin_y + 0.4) & (np.abs(x) < 0.9 * half_mouth)
    front = points[:, 2] > mean[:, 2].max() - 7.0
    return _skin_area(points, model) | ((forehead | chin) & front)


def _checked_area(points, model, material):
    """Mask of mean-shape points (n,3) of a material whose colour should be skin on every
    face.  M_Face: below the eyes (cheeks, jaw, chin, neck) except the mouth and the
    nostrils, and beside the eyes from a centimetre past their outer corners (temples,
    ears) up to the brows; M_BackHead: below the eyes (the neck)."""
    lv = model.landmarks68
    mean = model.mean
    eye_y = mean[lv[[36, 45]], 1].mean()
    x, y = points[:, 0], points[:, 1]
    if material == "M_BackHead":
        return y < eye_y
    half_mouth = abs(mean[lv[54], 0])
    nose_y, chin_y = mean[lv[33], 1], mean[lv[8], 1]
    brow_y, half_eyes = mean[lv[17:27], 1].max(), abs(mean[lv[45], 0])
    mouth = (np.abs(x) < 1.4 * half_mouth) & (y < nose_y + 0.3) & (y > chin_y + 1.0)
    nose = (np.abs(x) < 0.8 * half_mouth) & (y < eye_y) & (y > nose_y - 0.2)
    beside = (np.abs(x) > half_eyes + 1.0) & (y < brow_y)
    return ((y < eye_y - 0.5) & ~mouth & ~nose) | beside


def _ear_area(points, model):
    """Mask of mean-shape points (n,3) on the ears: beside the jaw's top (iBUG points 0 and
    16) by more than 2.5 mm, from 6.7 cm below it up to the top of the pinna (the highest
    mean-head vertex standing 1 cm or more out beside the jaw's top, or the brows when
    none does), behind the cheek.  Above the pinna the head's side is hair as often as
    skin."""
    lv = model.landmarks68
    mean = model.mean
    top = mean[lv[16]]
    brow_y = mean[lv[17:27], 1].max()
    key = "pinna_top"
    if key not in model.cache:
        out = (np.abs(mean[:, 0]) > top[0] + 1.0) & (mean[:, 1] > top[1] - 6.7) \
            & (mean[:, 1] < brow_y) & (mean[:, 2] < top[2] - 1.2)
        model.cache[key] = min(mean[out, 1].max() + 0.25, brow_y - 0.75) if out.any() \
            else brow_y - 0.75
    x, y, z = points[:, 0], points[:, 1], points[:, 2]
    return (np.abs(x) > top[0] + 0.25) & (y > top[1] - 6.7) & (y < model.cache[key]) \
        & (z < top[2] - 1.2)


def _scalp_share(points, model):
    """(n,) in [0,1]: how far mean-shape points (n,3) of the back of the head lie in the
    hair: 1 from 2 cm above the outer eye corners up, falling smoothly to 0 at the mouth's
    height (the neck)."""
    lv = model.landmarks68
    mean = model.mean
    eye_y = mean[lv[[36, 45]], 1].mean()
    mouth_y = mean[lv[[48, 54]], 1].mean()
    return _smoothstep((points[:, 1] - mouth_y) / (eye_y + 2.0 - mouth_y))


def _face_scalp_share(points, model):
    """(n,) in [0,1]: how far mean-shape points (n,3) of the face tile lie in the hair where
    it reaches the scalp: beside the eyes from a centimetre past their outer corners (the
    temples, the side of the head above and behind the ear) and above the brows; 1 from 2 cm
    above the outer eye corners up (as ``_scalp_share``), falling smoothly to 0 at their
    height (the face's side below them is skin); 0 on the ears (``_ear_area``) and on the
    rest of the face."""
    lv = model.landmarks68
    mean = model.mean
    eye_y = mean[lv[[36, 45]], 1].mean()
    brow_y, half_eyes = mean[lv[17:27], 1].max(), abs(mean[lv[45], 0])
    scalp = (np.abs(points[:, 0]) > half_eyes + 1.0) | (points[:, 1] > brow_y)
    return np.where(scalp & ~_ear_area(points, model),
                    _smoothstep((points[:, 1] - eye_y) / 2.0), 0.0)


def _chroma(colours):
    """(n,3) RGB -> (n,2) log(R/G), log(B/G) (brightness-free), and luma (n,)."""
    c = np.maximum(np.asarray(colours, np.float64), 1.0)
    return (np.stack([np.log(c[:, 0] / c[:, 1]), np.log(c[:, 2] / c[:, 1])], 1),
            c @ np.array([0.2126, 0.7152, 0.0722]))


def _skin_likeness(colours, skin, config):
    """Weight factor (m,) float32 in [0,1] per colour (3,m) from how much cooler it is than
    the coolest of the face's skin (``skin`` from ``_skin_chroma``): less red or more blue,
    relative to green, than 95% of the cheeks and nose, in units of their spread; 1 within
    ``config.skin_check`` of that, 0 from twice it.  Warmer colours (skin in shadow, lips,
    a blush) keep 1, and so do colours darker than a quarter of the skin's luma (their
    chromaticity is noise)."""
    coolest, spread, luma = skin
    c = np.maximum(colours, np.float32(1.0))
    log = np.log(c)
    red = (log[0] - log[1]) - np.float32(coolest[0])
    np.minimum(red, 0, out=red)
    red /= np.float32(spread[0])
    blue = (log[2] - log[1]) - np.float32(coolest[1])
    np.maximum(blue, 0, out=blue)
    blue /= np.float32(spread[1])
    d = np.sqrt(red * red + blue * blue)
    k = config.skin_check
    y = np.float32(0.2126) * c[0] + np.float32(0.7152) * c[1] + np.float32(0.0722) * c[2]
    return np.where(y < np.float32(0.25 * luma), np.float32(1.0),
                    _smoothstep((np.float32(2 * k) - d) / np.float32(k)))


def _skin_chroma(colours, config):
    """The coolest chromaticity of skin colours (n,3): (the 5th percentile of log R/G and
    the 95th of log B/G (2,), their spread (2,): 1.4826 x the median absolute deviation,
    floored at ``config.skin_spread``, and the median luma), over the colours not darker
    than a quarter of the median luma (a shadow's chromaticity is noise)."""
    ch, y = _chroma(colours)
    ch = ch[y >= 0.25 * np.median(y)]
    spread = np.maximum(1.4826 * np.median(np.abs(ch - np.median(ch, axis=0)), axis=0),
                        config.skin_spread)
    coolest = np.array([np.percentile(ch[:, 0], 5), np.percentile(ch[:, 1], 95)])
    return coolest, spread, float(np.median(y))


def _skin_reference(colours, config):
    """The skin check's reference (``_skin_chroma``) from the well-seen cheek and nose
    colours (n,3); None when the check is off or fewer than ``config.skin_min_texels``."""
    if config.skin_check is None or len(colours) < config.skin_min_texels:
        return None
    return _skin_chroma(colours, config)


def _check_skin(weight, colour, checked, skin_chroma, config):
    """``weight`` (n,) times ``_skin_likeness`` of ``colour`` (3,n) where ``checked`` (n,)
    and the weight is > 0, in place."""
    some = np.flatnonzero(checked & (weight > 0))
    if len(some):
        weight[some] *= _skin_likeness(np.take(colour, some, axis=1), skin_chroma, config)
