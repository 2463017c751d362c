"""How the photo's segmentation (``core.texture.segmentation``) decides the pixels its seeds
leave uncertain, and the colour models it labels them with: OpenCV's graph cut started from
the certain regions' colours, the numpy fallback's histograms, the face's skin colours.

Images are (h,w,3) uint8 RGB on the segmentation's working grid; seeds (h,w) uint8 in
OpenCV's ``cv2.GC_*`` values (0 certain background, 1 certain person, 2 probable
background, 3 probable person); colours sRGB 0..255.
"""

import numpy as np

#: Fewer certain pixels of a class than this and its colour model takes the probable ones too.
MIN_SAMPLES = 50


def _box(a, r):
    """Mean of (h,w) float ``a`` over (2r+1)^2 boxes (edges clamped), by cumulative sums."""
    r = int(r)
    if r < 1:
        return a.astype(np.float32)
    h, w = a.shape
    p = np.pad(a.astype(np.float64), r, mode="edge")
    c = np.zeros((p.shape[0] + 1, p.shape[1] + 1))
    c[1:, 1:] = p.cumsum(0).cumsum(1)
    k = 2 * r + 1
    s = c[k:k + h, k:k + w] - c[:h, k:k + w] - c[k:k + h, :w] + c[:h, :w]
    return (s / (k * k)).astype(np.float32)


def _grabcut(small, seeds, config):
    """(h,w) bool, the person: OpenCV's graph cut on the seeds (h,w) uint8 (cv2.GC_*), its
    colour models started from the certain regions' colours (``_colour_model``: the certain
    face, seed 1, and the certain background, seed 0, or with fewer than ``MIN_SAMPLES``
    pixels there the probable ones too) and re-learnt from its own cut each iteration
    (``cv2.GC_EVAL``).  OpenCV's own start (``cv2.GC_INIT_WITH_MASK``) clusters the probable
    regions' colours with k-means from its global random state: its cut then depends on
    what ran before in the process, and the probable background, where hair reaches past
    the fitted head, teaches the background model the hair's colours."""
    import cv2
    mask = seeds.copy()
    if not np.isin(mask, (0, 2)).any() or not np.isin(mask, (1, 3)).any():
        return np.isin(mask, (1, 3))
    bgr = np.ascontiguousarray(small[..., ::-1])
    pixels = bgr.reshape(-1, 3)
    models = []
    for certain, probable in ((0, 2), (1, 3)):
        chosen = mask.ravel() == certain
        if chosen.sum() < MIN_SAMPLES:
            chosen |= mask.ravel() == probable
        models.append(_colour_model(pixels[chosen]))
    cv2.grabCut(bgr, mask, None, models[0], models[1], config.iterations, cv2.GC_EVAL)
    return np.isin(mask, (cv2.GC_FGD, cv2.GC_PR_FGD))


def _colour_model(pixels, k=5, rounds=10, most=20000):
    """(1, 13 k) float64: a Gaussian mixture of the colours (n,3) in OpenCV's grabCut layout
    (k weights, k means (3,), k covariances (3,3), row-major), from k-means started on k
    equal groups along the colours' first principal axis (no randomness; at most ``most``
    colours, evenly spaced, are clustered); covariances get 4 levels^2 on the diagonal (a
    flat backdrop's colours spread by nothing), clusters of fewer than 4 colours weigh 0."""
    x = np.asarray(pixels, np.float64)
    if len(x) > most:
        x = x[np.linspace(0, len(x) - 1, most).astype(np.int64)]
    centre = x.mean(axis=0)
    _, _, axes = np.linalg.svd(x - centre, full_matrices=False)
    groups = np.array_split(np.argsort((x - centre) @ axes[0], kind="stable"), k)
    means = np.array([x[g].mean(axis=0) if len(g) else centre for g in groups])
    square = np.einsum("nd,nd->n", x, x)[:, None]
    for _ in range(rounds):
        label = (square - 2 * x @ means.T + (means * means).sum(axis=1)).argmin(axis=1)
        count = np.bincount(label, minlength=k)
        sums = np.stack([np.bincount(label, x[:, d], minlength=k) for d in range(3)], 1)
        means = np.where(count[:, None] > 0, sums / np.maximum(count, 1)[:, None], means)
    model = np.zeros(13 * k)
    for j in range(k):
        member = x[label == j]
        if len(member) < 4:
            continue
        model[j] = len(member) / len(x)
        model[k + 3 * j:k + 3 * j + 3] = member.mean(axis=0)
        model[4 * k + 9 * j:4 * k + 9 * j + 9] = (np.cov(member.T) + 4.0 * np.eye(3)).ravel()
    return model[None]


def _histogram_cut(small, seeds, head_px):
    """(h,w) bool, the person without OpenCV: colour histograms (16 levels per channel,
    smoothed) of the certain face (seed 1) and the certain background (seed 0); each
    uncertain pixel's posterior from their likelihood ratio and a prior (0.7 in the
    silhouette, 0.3 in the ring), averaged over a neighbourhood of 1.5% of the head and
    taken from one half."""
    bins = (small.astype(np.int64) // 16)
    index = (bins[..., 0] * 16 + bins[..., 1]) * 16 + bins[..., 2]
    face = np.bincount(index[seeds == 1], minlength=4096).astype(np.float64)
    back = np.bincount(index[seeds == 0], minlength=4096).astype(np.float64)
    if back.sum() == 0:
        return np.isin(seeds, (1, 3))
    face, back = (_smooth_histogram(hist) for hist in (face, back))
    ratio = face[index] / np.maximum(back[index], 1e-12)
    prior = np.where(seeds == 3, 0.7, 0.3)
    odds = ratio * prior / (1 - prior)
    posterior = odds / (1 + odds)
    posterior[seeds == 1], posterior[seeds == 0] = 1.0, 0.0
    smoothed = _box(posterior, max(int(round(0.015 * head_px)), 1))
    return (smoothed > 0.5) & (seeds != 0)


def _smooth_histogram(hist):
    """A (4096,) count histogram of 16^3 colour bins as a density: blurred by one bin along
    each channel, with a floor of one count spread over all bins."""
    h = hist.reshape(16, 16, 16)
    for axis in range(3):
        h = 0.5 * h + 0.25 * (np.roll(h, 1, axis) + np.roll(h, -1, axis))
    h = h.ravel() + 1.0 / 4096
    return h / h.sum()


def _cooler_than_skin(pixels, skin):
    """(n,) how much cooler colours (n,3) are than the coolest of the face's skin colours
    (m,3), brightness aside: in log R/G below its 5th percentile and log B/G above its 95th,
    in spreads of the skin's (1.4826 median absolute deviations, at least 0.04); 0 for
    colours darker than a quarter of the skin's median luma (their hue is noise)."""
    def chroma(c):
        c = np.maximum(c, 1.0)
        return np.log(c[:, 0] / c[:, 1]), np.log(c[:, 2] / c[:, 1]), c @ [0.2126, 0.7152, 0.0722]
    red, blue, luma = chroma(skin)
    spread = [max(1.4826 * np.median(np.abs(v - np.median(v))), 0.04) for v in (red, blue)]
    r, b, y = chroma(pixels)
    cooler = np.hypot(np.minimum(r - np.percentile(red, 5), 0) / spread[0],
                      np.maximum(b - np.percentile(blue, 95), 0) / spread[1])
    return np.where(y < 0.25 * np.median(luma), 0.0, cooler)


def _distance(pixels, mean, inverse):
    """(n,) the Mahalanobis distances of colours (n,3) from a model's mean (3,) and inverse
    covariance (3,3) (``_skin_model``)."""
    d = pixels - mean
    return np.sqrt(np.maximum(np.einsum("nd,de,ne->n", d, inverse, d), 0))


def _skin_model(pixels):
    """The face polygon's colours (n,3) float: mean (3,), inverse covariance (3,3) of the 70%
    nearest its median (eyes, brows, lips and nostrils left out), and the median (3,)."""
    median = np.median(pixels, axis=0)
    d = np.linalg.norm(pixels - median, axis=1)
    core = pixels[d <= np.percentile(d, 70)] if len(pixels) > 10 else pixels
    mean = core.mean(axis=0)
    cov = np.cov(core.T) if len(core) > 3 else np.eye(3)
    cov = cov + np.eye(3) * 4.0                                  # at least 2 levels of spread
    return mean, np.linalg.inv(cov), median
