"""The linear solves of the MAP point fit (``core.fitting.map_fit``; paper, Section 4, Eq. 22).

``map_solve`` is Eq. 22 for the identity alone; ``map_solve_with_expression`` adds the
ICT model's expression weights e in [0, 1] with an exponential prior (an L1 penalty), the
identity eliminated exactly, leaving a small box-constrained quadratic in e solved by
accelerated projected gradient (``box_qp``); ``skew_columns`` is the rotation's first-order
Jacobian of rotated points.  Plain numpy, float64; residuals and columns in whatever units
the caller uses (the fit's: cm).
"""

import numpy as np

__all__ = ["map_solve", "map_solve_with_expression", "box_qp", "skew_columns"]


def map_solve(Q, y, eta):
    """Eq. 22: c = V diag(w / (w^2 + eta)) U^T y, with Q = U diag(w) V^T."""
    U, w, Vt = np.linalg.svd(Q, full_matrices=False)
    return Vt.T @ ((w / (w * w + eta)) * (U.T @ y))


def box_qp(H, g, x, iterations=2000, tol=1e-10):
    """min 1/2 x^T H x - g^T x over 0 <= x <= 1 (H positive semi-definite), from x:
    accelerated projected gradient (FISTA with restarts)."""
    step = 1.0 / max(np.linalg.eigvalsh(H)[-1], 1e-12)
    x = np.clip(x, 0.0, 1.0)
    z, t = x.copy(), 1.0
    for _ in range(iterations):
        new = np.clip(z - step * (H @ z - g), 0.0, 1.0)
        if np.abs(new - x).max() < tol:
            return new
        t_next = (1 + np.sqrt(1 + 4 * t * t)) / 2
        momentum = (t - 1) / t_next
        if (new - x) @ (H @ new - g) > 0:          # going uphill: restart the momentum
            momentum, t_next = 0.0, 1.0
        z, x, t = new + momentum * (new - x), new, t_next
    return x


def map_solve_with_expression(Q, D, y, eta, mean, e):
    """Eq. 22 with expression columns D (m, E) beside the identity's Q (m, K): minimises
    ||Q c + D e - y||^2 + eta ||c||^2 + 2 eta / mean * sum(e) over 0 <= e <= 1 (the
    exponential prior of the weights, scaled like Eq. 21), the identity eliminated exactly
    (for fixed e it is map_solve(Q, y - D e, eta)).  Returns (c, e)."""
    # min_c ||Q c - r||^2 + eta ||c||^2 = r^T S r with S = eta (Q Q^T + eta I)^-1.
    S = eta * np.linalg.inv(Q @ Q.T + eta * np.eye(len(Q)))
    e = box_qp(D.T @ S @ D, D.T @ S @ y - eta / mean, e)
    return map_solve(Q, y - D @ e, eta), e


def skew_columns(X):
    """(n,3) -> (n,3,3): d(R [w]x X)/dw = -R [X]x, returned as -[X]x per point."""
    n = len(X)
    S = np.zeros((n, 3, 3))
    S[:, 0, 1], S[:, 0, 2] = X[:, 2], -X[:, 1]
    S[:, 1, 0], S[:, 1, 2] = -X[:, 2], X[:, 0]
    S[:, 2, 0], S[:, 2, 1] = X[:, 1], -X[:, 0]
    return S
