"""Model fitting: the MAP fit to 2D feature points (paper, Section 4)."""

from .map_fit import (OBSERVABLE_EXPRESSIONS, LandmarkFit, LandmarkFitConfig, fit_landmarks,
                      map_solve)

__all__ = ["LandmarkFit", "LandmarkFitConfig", "fit_landmarks", "map_solve",
           "OBSERVABLE_EXPRESSIONS"]
