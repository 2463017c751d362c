"""The learned parts of the corner stages, as scikit-learn style estimators.

``__init__`` stores hyper-parameters, ``fit`` returns self, learned state ends in ``_``;
``model()`` hands the learned arrays to the numpy prediction of ``core`` (which is what ships).
scikit-learn and scipy are used here only (STYLE.md, habit 5).
"""

import numpy as np
from scipy.linalg import cho_factor, cho_solve

from ..detection.crop import REFERENCE_SIZE
from ..landmarks.regression import RegressionModel, downscale, rbf, window_offsets, windows
from ..landmarks.refinement import ClassifierModel

__all__ = ["RegressorArrays", "CornerClassifier", "fit_gaussian"]


class RegressorArrays:
    """The 6 x 144 kernel ridge regressors of Section 2.2, one solve per window (12 outputs).

    fit(grey (N, 200, 200), corners (N, 6, 2) crop px).  Equivalent to
    ``sklearn.kernel_ridge.KernelRidge(alpha=ridge, kernel="rbf", gamma=gamma)`` fitted on
    each window's normalised k*k inputs with the targets minus their mean.
    """

    def __init__(self, gamma=0.05, ridge=1.0, window=9, scale=0.1):
        self.gamma = gamma
        self.ridge = ridge
        self.window = window
        self.scale = scale

    def fit(self, grey, corners):
        size = int(round(REFERENCE_SIZE * self.scale))
        self.images_ = downscale(np.asarray(grey, np.float32), size)
        y = np.asarray(corners, np.float64).reshape(len(grey), -1)
        self.target_mean_ = y.mean(axis=0)
        y = y - self.target_mean_
        x = windows(self.images_, window_offsets(size, self.window), self.window)
        coef = np.empty((len(x), len(y), y.shape[1]), np.float32)
        eye = self.ridge * np.eye(len(y))
        for w in range(len(x)):
            xw = x[w].astype(np.float64)
            sq = np.einsum("nd,nd->n", xw, xw)
            k = rbf(sq[:, None], sq[None, :], xw @ xw.T, self.gamma)
            coef[w] = cho_solve(cho_factor(k + eye, lower=True), y)
        self.dual_coef_ = coef
        return self

    def model(self, dtype=np.float32):
        return RegressionModel(self.images_.astype(dtype), self.dual_coef_.astype(dtype),
                               self.target_mean_, float(self.gamma), int(self.window),
                               float(self.scale))


class CornerClassifier:
    """RBF SVM on PCA-projected 31x31 windows for one (left-side) corner, Section 2.3.

    fit(patches (n, 31*31) normalised, labels (n,) in {0, 1}).  gamma="scale" means
    gamma_scale / (d * variance of the projected windows), scikit-learn's rule times a factor.  ``components`` principal
    axes of the training windows replace the raw 961 inputs (a deviation from the paper that
    keeps the support vectors small and the search fast).
    """

    def __init__(self, components=64, C=1.0, gamma="scale", gamma_scale=1.0):
        self.components = components
        self.C = C
        self.gamma = gamma
        self.gamma_scale = gamma_scale

    def fit(self, patches, labels):
        from sklearn.svm import SVC
        patches = np.asarray(patches, np.float32)
        self.mean_ = patches.mean(axis=0)
        _, _, vt = np.linalg.svd(patches[:: max(1, len(patches) // 4000)] - self.mean_,
                                 full_matrices=False)
        self.basis_ = vt[: self.components].astype(np.float32)
        z = (patches - self.mean_) @ self.basis_.T
        gamma = self.gamma
        if gamma == "scale":
            gamma = self.gamma_scale / (z.shape[1] * z.var())
        self.svc_ = SVC(C=self.C, kernel="rbf", gamma=gamma, cache_size=1000).fit(z, labels)
        self.gamma_ = float(gamma)
        self.support_vectors_ = self.svc_.support_vectors_.astype(np.float32)
        self.dual_coef_ = self.svc_.dual_coef_.ravel().astype(np.float32)
        self.intercept_ = float(self.svc_.intercept_[0])
        return self

    def model(self, reference):
        return ClassifierModel(self.mean_, self.basis_, self.support_vectors_,
                               self.dual_coef_, self.intercept_, self.gamma_, reference)


def fit_gaussian(samples):
    """Mean (d,) and covariance (d, d) of (n, d) samples (float64)."""
    samples = np.asarray(samples, np.float64)
    return samples.mean(axis=0), np.cov(samples, rowvar=False)
