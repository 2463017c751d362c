"""Synthetic training crops of model faces for the corner network (issue 18), exact by construction.

A face comes from ``core.fitting.synthetic.synthetic_face`` (identity c ~ N(0, 1), three of the
observable expressions, yaw up to ``max_yaw``, pitch and roll, the colour model's albedo with
its modes), drawn again here with what a training crop needs beyond it: an iris and pupil on
the eyeballs (``synthetic_face`` paints them one flat grey), the mouth's inside (socket,
gums and tongue, teeth: dark where the mouth opens), for a share a hard side light (ambient
low, a strong directed part from the side) instead of its soft random light, and a background
that is not flat: a blurred, flipped, recoloured strip of a faces68 training photo's border,
or a noise texture of a few scales, over a gradient.  Pictures are square, their side drawn
log-uniformly from ``sizes`` (the face's crop then spans about 0.7 of it: small sides give the
blurry upsampled crops of faces68's small faces, large ones sharp studio-like crops),
sRGB with Gaussian noise, 8 bit.

Targets: the model's landmark vertices of the seven named points (iBUG 36, 39, 42, 45, 48, 54,
30: ``MorphableModel.landmarks68`` of those, fixed vertices, none on the outline) projected by
the face's pose, with no noise: the model's own convention, which the corner network's
training moves faces68's annotation to.  Crops are framed exactly as
``core.training.cnn.training_crops`` frames real faces (``face_square`` of the six corners
turned upright by their roll, ``CROP_JITTER``), grey, 200 x 200, crop px; a share mirrored
(``mirror_crops``).  Face i of a seed is drawn from ``default_rng([seed, i])``, so a face does
not depend on how many are drawn; the crops are cached outside the repository.

Backgrounds read the faces68 training people less the calibration people only
(``core.training.cnn.fit_records``): never the calibration or validation people.
"""

from dataclasses import dataclass, replace

import numpy as np

from .cnn import IBUG_SEVEN, frame_face

__all__ = ["SyntheticCropConfig", "SyntheticRender", "render_face", "face_geometry",
           "synthetic_crops", "drawn_crops", "regions_in", "IBUG_SEVEN"]

#: Regions drawn and their kind in ``SyntheticRender.regions``: 1 skin, 2 eyeball, 3 mouth.
DRAWN = {"face": 1, "head_and_neck": 1, "eyeball_left": 2, "eyeball_right": 2,
         "mouth_socket": 3, "gums_and_tongue": 3, "teeth": 3}
#: Linear albedo of the mouth's inside.
MOUTH = {"mouth_socket": (0.06, 0.025, 0.025), "gums_and_tongue": (0.30, 0.07, 0.07),
         "teeth": (0.55, 0.52, 0.45)}


@dataclass(frozen=True)
class SyntheticCropConfig:
    """max_yaw, max_pitch, max_roll: degrees (uniform within +-; pitch and roll are
    ``synthetic_face``'s own +-10 / +-8 when left at those); sizes: (smallest, largest)
    picture side px, log-uniform; face_height: the mean face's height (chin to brows,
    12 cm) as a share of the side; side_light: share of faces under a hard side light;
    photo_background: share of backgrounds from training photos (the rest noise
    textures); noise: (low, high) Gaussian noise sigma, sRGB levels of 255; mirrored:
    share of crops flipped left to right."""

    max_yaw: float = 35.0
    sizes: tuple = (140, 560)
    face_height: float = 0.4
    side_light: float = 0.4
    photo_background: float = 0.5
    noise: tuple = (1.0, 4.0)
    mirrored: float = 0.5


@dataclass(frozen=True, eq=False)
class SyntheticRender:
    """image (S, S, 3) uint8 sRGB; points68 (68, 2) px, exact (the outline's on the occluding
    contour); regions (S, S) uint8: 0 background, 1 skin, 2 eyeball, 3 mouth's inside;
    face: the ``core.fitting.synthetic.SyntheticFace`` drawn (its image unused); lighting
    (9, 3) the light the image was drawn under; side_light: whether it is a hard side light."""

    image: np.ndarray
    points68: np.ndarray
    regions: np.ndarray
    face: object
    lighting: np.ndarray
    side_light: bool


def _eye_albedo(model, albedo, rng):
    """Paint an iris (a random brown to blue-grey, radius ~0.6 cm) and a pupil on the eyeballs
    of albedo (N, 3) linear, in place, around each eyeball's most forward (+z) point."""
    iris = np.array([0.10, 0.06, 0.035]) * rng.uniform(0.5, 1.6) if rng.random() < 0.7 \
        else np.array([0.09, 0.11, 0.13]) * rng.uniform(0.6, 1.5)
    sclera = np.array([0.55, 0.5, 0.47]) * rng.uniform(0.7, 1.0)
    X = model.mean.astype(np.float64)
    for name in ("eyeball_left", "eyeball_right"):
        v = model.region_vertices(name)
        p = X[v]
        front = p[np.argmax(p[:, 2])]
        r = np.linalg.norm(p[:, :2] - front[:2], axis=1)
        albedo[v] = sclera
        albedo[v[r < 0.6]] = iris
        albedo[v[r < 0.25]] = 0.015


def _side_light(rng):
    """(9, 3) a hard light from one side: low ambient, a strong directed part mostly along
    camera x (either side), a little from above and the front."""
    d = np.array([rng.choice([-1, 1]) * rng.uniform(0.7, 1.0), rng.uniform(-0.1, 0.5),
                  rng.uniform(0.1, 0.6)])
    d /= np.linalg.norm(d)
    gains = rng.uniform(0.85, 1.1, 3)
    L = np.zeros((9, 3))
    L[0] = gains * rng.uniform(0.15, 0.4)
    L[1:4] = np.outer(d, gains * rng.uniform(0.7, 1.0))
    return L


def _noise_background(size, rng):
    """(size, size, 3) linear: blurred noise of two or three scales, per channel, over a
    gradient, in [0, 1]."""
    import cv2
    out = np.zeros((size, size, 3), np.float32)
    for sigma in rng.choice([2.0, 6.0, 15.0, 40.0], rng.integers(2, 4), replace=False):
        n = cv2.GaussianBlur(rng.normal(0, 1, (size, size, 3)).astype(np.float32), (0, 0),
                             sigma * size / 400)
        out += n / (n.std() + 1e-6) * rng.uniform(0.03, 0.12)
    ramp = np.linspace(-1, 1, size, dtype=np.float32)
    angle = rng.uniform(0, 2 * np.pi)
    grad = np.cos(angle) * ramp[None, :] + np.sin(angle) * ramp[:, None]
    base = rng.uniform(0.03, 0.5, 3)
    return np.clip(base + out + grad[..., None] * rng.uniform(0, 0.15), 0, 1)


def _photo_background(size, photo, rng):
    """(size, size, 3) linear: a strip along one border of ``photo`` (H, W, 3) uint8 sRGB
    (a third of it, away from its face), resized, maybe flipped, blurred and recoloured."""
    import cv2
    from ..texture.shading import srgb_to_linear
    h, w = photo.shape[:2]
    side = rng.integers(4)
    strip = [photo[:, : w // 3], photo[:, -(w // 3):], photo[: h // 3], photo[-(h // 3):]][side]
    img = cv2.resize(np.ascontiguousarray(strip), (size, size), interpolation=cv2.INTER_LINEAR)
    if rng.random() < 0.5:
        img = img[:, ::-1]
    img = cv2.GaussianBlur(img.astype(np.float32), (0, 0), rng.uniform(1.0, 4.0) * size / 200)
    lin = srgb_to_linear(np.clip(img / 255.0, 0, 1))
    return np.clip(lin * rng.uniform(0.6, 1.3, 3), 0, 1)


def render_face(model, colour, rng, config=SyntheticCropConfig(), photos=()):
    """A ``SyntheticRender`` drawn with ``rng`` (numpy Generator): ``synthetic_face``'s face,
    drawn again with eyes, mouth, light and background as the module docstring says;
    ``photos``: a list of (H, W, 3) uint8 pictures for backgrounds (empty: noise only)."""
    from ..fitting.synthetic import synthetic_face
    from ..texture.rendering import render_lit, vertex_normals
    from ..texture.shading import linear_to_srgb
    c = config
    size = int(round(np.exp(rng.uniform(*np.log(c.sizes)))))
    face = synthetic_face(model, colour, rng, width=size, height=size, max_yaw=c.max_yaw,
                          noise=0.0, point_noise=0.0, face_height=c.face_height)
    albedo = face.albedo.copy()
    _eye_albedo(model, albedo, rng)
    for name, a in MOUTH.items():
        albedo[model.region_vertices(name)] = np.array(a) * rng.uniform(0.7, 1.2)
    side = bool(rng.random() < c.side_light)
    light = _side_light(rng) if side else face.lighting
    kind = np.zeros(model.n_vertices, np.uint8)
    for name, k in DRAWN.items():
        kind[model.region_vertices(name)] = k
    tri = model.triangles[(kind[model.triangles] > 0).all(1)]
    X = face.vertices
    normals = vertex_normals(X, tri) @ face.pose.rotation.T
    linear, raster = render_lit(face.pose.transform(X), tri, normals, albedo, light, size,
                                size)
    mask = raster.mask
    regions = np.zeros((size, size), np.uint8)
    regions[mask] = kind[tri[raster.triangle[mask], 0]]
    if len(photos) and rng.random() < c.photo_background:
        back = _photo_background(size, photos[rng.integers(len(photos))], rng)
    else:
        back = _noise_background(size, rng)
    linear = np.where(mask[..., None], np.clip(linear, 0, None), back)
    srgb = linear_to_srgb(linear) * 255 + rng.normal(0, rng.uniform(*c.noise), linear.shape)
    image = np.clip(srgb + 0.5, 0, 255).astype(np.uint8)
    return SyntheticRender(image, face.points68, regions, face, light, side)


def face_geometry(model, rng, config=SyntheticCropConfig()):
    """The shape and camera of the face ``render_face(model, colour, rng, config)`` draws,
    without drawing its pictures: (vertices (N, 3) cm, model coordinates; the ``Pose``).
    The picture's side, then ``core.fitting.synthetic.synthetic_geometry``, the draws
    ``render_face`` makes before it renders, so a face's targets can be projected again from
    other vertices without rendering it (``tests/core/training/test_descent_nose.py`` holds
    it to ``render_face``'s face)."""
    from ..fitting.synthetic import synthetic_geometry
    c = config
    size = int(round(np.exp(rng.uniform(*np.log(c.sizes)))))
    _, _, X, pose = synthetic_geometry(model, rng, size, size, c.max_yaw,
                                       face_height=c.face_height)
    return X, pose


def frame_crop(image, p68, rng, regions=None):
    """The training crop of one face as ``core.training.cnn.training_crops`` frames it: the
    square of the six corners (``p68[IBUG_SEVEN[:6]]``, px) turned upright by their roll,
    jittered by ``CROP_JITTER``.  Returns the FaceCrop (its image RGB uint8, 200 x 200), and
    the regions (200, 200) uint8 sampled nearest into it when given."""
    crop = frame_face(image, p68, rng)
    return crop, (None if regions is None else regions_in(crop, regions))


def regions_in(crop, regions):
    """A render's regions (S, S) uint8 sampled nearest into ``crop`` (a FaceCrop): (n, n)."""
    n = crop.image.shape[0]
    jj, ii = np.meshgrid(np.arange(n), np.arange(n))
    src = crop.to_original(np.stack([jj.ravel(), ii.ravel()], 1).astype(np.float64))
    x = np.clip(np.round(src[:, 0]).astype(int), 0, regions.shape[1] - 1)
    y = np.clip(np.round(src[:, 1]).astype(int), 0, regions.shape[0] - 1)
    return regions[y, x].reshape(n, n)


def background_photos(records, count=300, seed=0):
    """Up to ``count`` photos (H, W, 3) uint8 of ``records`` for backgrounds: the first
    ``count`` of a permutation seeded ``seed``, in the records' order."""
    from ..io.images import read_image
    order = np.random.default_rng(seed).permutation(len(records))[:count]
    return [read_image(records[i].image) for i in sorted(order)]


def synthetic_crops(n, seed=0, config=SyntheticCropConfig(), cache_dir="/tmp/likeness_synthetic_crops",
                    log=None, with_regions=False):
    """n synthetic crops: grey (n, 200, 200) uint8 and the seven named points' exact targets
    (n, 7, 2) crop px (NAMES order, the model's landmark vertices projected), face i from
    ``default_rng([seed, i])``; a share ``config.mirrored`` mirrored (``mirror_crops``: the
    points swap sides).  With ``with_regions`` also the regions (n, 200, 200) uint8 of
    ``SyntheticRender`` in the crops (not cached).  Cached under ``cache_dir`` (None: not)."""
    from ..io.imageops import to_grey
    from .cnn import CROP_JITTER
    from .corner_data import mirror_crops

    def one_crop(r, rng):
        crop, reg = frame_crop(r.image, r.points68, rng, r.regions if with_regions else None)
        g = np.clip(to_grey(crop.image) + 0.5, 0, 255).astype(np.uint8)[None]
        p = crop.from_original(r.points68[IBUG_SEVEN])[None]
        if rng.random() < config.mirrored:
            g, p = mirror_crops(g, p)
            reg = None if reg is None else reg[:, ::-1]
        return g[0], p[0], reg

    return drawn_crops(n, seed, config, (n, seed, config, CROP_JITTER, "v1"), cache_dir,
                       len(IBUG_SEVEN), one_crop, log, "synthetic face", with_regions)


def drawn_crops(n, seed, config, key, cache_dir, n_points, one_crop, log=None,
                label="synthetic face", with_regions=False):
    """What the synthetic crop generators share: n faces of ``render_face`` (face i from
    ``default_rng([seed, i])``, its backgrounds from the fit people's photos), each made a
    crop by ``one_crop(render, rng)`` -> (grey (200, 200) uint8, points (n_points, 2) crop
    px, regions (200, 200) uint8 or None); returns (grey, points) or, with
    ``with_regions``, (grey, points, regions) stacked.  Cached (not with regions) under
    ``cache_dir`` (None: not) by the sha256 of ``repr(key)``, everything that makes them."""
    import hashlib
    from pathlib import Path
    from ..fitting.synthesis import colour_model_or_standin
    from ..model.morphable_model import load_model
    from .cnn import fit_records
    name = hashlib.sha256(repr(key).encode()).hexdigest()[:16]
    cache = None if cache_dir is None else Path(cache_dir) / f"{name}.npz"
    if cache is not None and cache.is_file() and not with_regions:
        with np.load(cache) as d:
            return d["grey"], d["points"]
    model = load_model()
    colour = colour_model_or_standin(model)
    photos = background_photos(fit_records(), seed=seed) if config.photo_background > 0 else []
    grey = np.empty((n, 200, 200), np.uint8)
    points = np.empty((n, n_points, 2))
    regions = np.empty((n, 200, 200), np.uint8) if with_regions else None
    for i in range(n):
        rng = np.random.default_rng([seed, i])
        grey[i], points[i], reg = one_crop(render_face(model, colour, rng, config, photos), rng)
        if with_regions:
            regions[i] = reg
        if log and (i + 1) % 200 == 0:
            log(f"{label} {i + 1} of {n}")
    if cache is not None:
        cache.parent.mkdir(parents=True, exist_ok=True)
        np.savez(cache, grey=grey, points=points)
    return (grey, points, regions) if with_regions else (grey, points)


def with_config(**fields):
    """``SyntheticCropConfig`` with ``fields`` replaced (for the command line)."""
    return replace(SyntheticCropConfig(), **fields)
