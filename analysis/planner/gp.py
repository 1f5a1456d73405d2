"""A Gaussian process on the normalised gait (numpy/scipy): Matern 5/2 ARD over the four continuous inputs, times a
2 x 2 direction correlation (a backward twin's thrust mirrors its forward gait's), known per-gait noise plus a fitted
nugget; closed-form prediction, leave-one-out residuals and integrated-variance reduction.

Hyperparameters (log lengthscales, log signal variance, atanh of the direction correlation, log nugget) are fitted by
maximising the marginal likelihood under weak priors (L-BFGS-B, analytic gradient), warm-started from the previous
fit: deterministic for the same inputs, so a planner rebuilt from the journal makes the same choices.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import cho_solve, cholesky, solve_triangular
from scipy.optimize import minimize

SQRT5 = math.sqrt(5.0)
DIMS = 4
#: prior means and widths of the hyperparameters (normalised inputs in [0, 1], standardised outputs)
PRIOR_MEAN = np.array([math.log(0.5)] * DIMS + [0.0, 0.0, math.log(1e-3)])
PRIOR_SD = np.array([1.0] * DIMS + [1.0, 2.0, 2.0])
BOUNDS = [(math.log(0.03), math.log(10.0))] * DIMS + [(math.log(0.05), math.log(20.0)), (-6.0, 6.0),
                                                       (math.log(1e-6), math.log(1.0))]
DEFAULT_THETA = PRIOR_MEAN.copy()


def _r2(x1: np.ndarray, x2: np.ndarray, ell: np.ndarray) -> np.ndarray:
    a, b = x1 / ell, x2 / ell
    r2 = (a * a).sum(1)[:, None] + (b * b).sum(1)[None, :] - 2.0 * a @ b.T
    return np.maximum(r2, 0.0)


def matern52(r2: np.ndarray) -> np.ndarray:
    """The Matern 5/2 correlation of squared scaled distances."""
    r = np.sqrt(r2)
    return (1.0 + SQRT5 * r + (5.0 / 3.0) * r2) * np.exp(-SQRT5 * r)


class GP:
    """One output's Gaussian process; `fit` then `predict`, `loo_residuals`, `variance_reduction`."""

    def __init__(self, theta: np.ndarray | None = None, two_directions: bool = True) -> None:
        self.theta = np.array(DEFAULT_THETA if theta is None else theta, float)
        self.two_directions = two_directions

    # -------------------------------------------------------------- kernel

    def _parts(self, theta: np.ndarray) -> tuple[np.ndarray, float, float, float]:
        ell = np.exp(theta[:DIMS])
        rho = math.tanh(theta[DIMS + 1]) if self.two_directions else 0.0
        return ell, math.exp(theta[DIMS]), rho, math.exp(theta[DIMS + 2])

    def kernel(self, x1: np.ndarray, d1: np.ndarray, x2: np.ndarray, d2: np.ndarray) -> np.ndarray:
        """The prior covariance between two gait sets (standardised units)."""
        ell, s2, rho, _ = self._parts(self.theta)
        b = np.where(d1[:, None] == d2[None, :], 1.0, rho)
        return s2 * matern52(_r2(x1, x2, ell)) * b

    def _nll(self, theta: np.ndarray) -> tuple[float, np.ndarray]:
        x, d, y, noise = self.x, self.d, self.y, self.noise
        ell, s2, rho, nug = self._parts(theta)
        diff = (x[:, None, :] - x[None, :, :]) / ell  # (n, n, DIMS)
        sq = diff * diff
        r2 = sq.sum(-1)
        r = np.sqrt(r2)
        e = np.exp(-SQRT5 * r)
        m = (1.0 + SQRT5 * r + (5.0 / 3.0) * r2) * e
        same = d[:, None] == d[None, :]
        b = np.where(same, 1.0, rho)
        k = s2 * m * b + np.diag(noise + nug)
        try:
            chol = cholesky(k, lower=True)
        except np.linalg.LinAlgError:
            return 1e25, np.zeros_like(theta)
        alpha = cho_solve((chol, True), y)
        kinv = cho_solve((chol, True), np.eye(len(y)))
        z = (theta - PRIOR_MEAN) / PRIOR_SD
        nll = 0.5 * y @ alpha + np.log(np.diag(chol)).sum() + 0.5 * (z * z).sum()
        w = 0.5 * (np.outer(alpha, alpha) - kinv)  # dNLL/dtheta_j = -sum(w * dK_j)
        grad = np.empty_like(theta)
        dm = (5.0 / 3.0) * (1.0 + SQRT5 * r) * e * s2 * b
        for i in range(DIMS):
            grad[i] = -(w * dm * sq[..., i]).sum()
        grad[DIMS] = -(w * (s2 * m * b)).sum()
        grad[DIMS + 1] = -(w * np.where(same, 0.0, s2 * m * (1.0 - rho * rho))).sum() if self.two_directions else 0.0
        grad[DIMS + 2] = -np.trace(w) * nug
        grad += z / PRIOR_SD
        return float(nll), grad

    # -------------------------------------------------------------- fitting and prediction

    def fit(self, x: np.ndarray, d: np.ndarray, y: np.ndarray, se: np.ndarray, optimise: bool = True,
            maxiter: int = 40) -> GP:
        """Fit on normalised gaits x (n, 4), directions d, values y with standard errors se (physical units)."""
        self.mu = float(y.mean())
        self.sd = float(y.std()) if len(y) > 1 and y.std() > 0 else 1.0
        self.x, self.d = np.asarray(x, float), np.asarray(d)
        self.y = (np.asarray(y, float) - self.mu) / self.sd
        self.noise = (np.asarray(se, float) / self.sd) ** 2
        if optimise and len(y) >= 4:
            res = minimize(self._nll, self.theta, jac=True, method="L-BFGS-B", bounds=BOUNDS,
                           options={"maxiter": maxiter})
            if np.all(np.isfinite(res.x)) and res.fun < 1e24:
                self.theta = np.asarray(res.x, float)
        _, _, _, nug = self._parts(self.theta)
        k = self.kernel(self.x, self.d, self.x, self.d) + np.diag(self.noise + nug)
        k[np.diag_indices_from(k)] += 1e-10
        self.chol = cholesky(k, lower=True)
        self.alpha = cho_solve((self.chol, True), self.y)
        return self

    @property
    def nugget(self) -> float:
        return self._parts(self.theta)[3]

    @property
    def prior_variance(self) -> float:
        """The prior (signal) variance of a gait, standardised units."""
        return self._parts(self.theta)[1]

    def predict(self, xs: np.ndarray, ds: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Posterior mean and variance of the noise-free value at xs (physical units)."""
        ks = self.kernel(xs, ds, self.x, self.d)
        mean = ks @ self.alpha
        v = solve_triangular(self.chol, ks.T, lower=True)
        var = np.maximum(self._parts(self.theta)[1] - (v * v).sum(0), 1e-12)
        return mean * self.sd + self.mu, var * self.sd ** 2

    def loo_residuals(self) -> np.ndarray:
        """Leave-one-out residuals of the measured values (physical units), in closed form."""
        kinv = cho_solve((self.chol, True), np.eye(len(self.y)))
        return self.alpha / np.diag(kinv) * self.sd

    def variance_reduction(self, xi: np.ndarray, di: np.ndarray, xc: np.ndarray, dc: np.ndarray,
                           noise_c: float) -> np.ndarray:
        """For each candidate c: the mean over the integration set xi of the posterior variance removed by measuring
        c with noise variance noise_c (standardised units): sum_j cov(j, c)^2 / (var(c) + noise_c) / len(xi)."""
        a = solve_triangular(self.chol, self.kernel(self.x, self.d, xi, di), lower=True)  # (n, M)
        b = solve_triangular(self.chol, self.kernel(self.x, self.d, xc, dc), lower=True)  # (n, C)
        cov = self.kernel(xi, di, xc, dc) - a.T @ b
        var_c = np.maximum(self._parts(self.theta)[1] - (b * b).sum(0), 1e-12)
        return (cov * cov).sum(0) / (var_c + noise_c) / len(xi)
