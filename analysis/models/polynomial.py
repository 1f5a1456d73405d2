"""Reduced-order families: linear and quartic polynomials in the gait values, fitted by ridge least squares."""

from __future__ import annotations

import itertools

import numpy as np
import torch

from analysis.models.base import N_INPUTS, N_OUTPUTS, ForwardNet

#: ridge strengths tried; the one with the lowest validation error is kept (no penalty on the intercept)
RIDGE_GRID = (0.0, 1e-6, 1e-4, 1e-3, 1e-2, 1e-1, 1.0, 10.0)
DIRECTION_INDEX = 4  # binary input: powers above 1 repeat it, so its exponent is capped at 1


def exponents(degree: int) -> np.ndarray:
    """(M, 5) exponents of every monomial of total degree <= `degree` (direction at most 1), constant first."""
    rows = [e for e in itertools.product(range(degree + 1), repeat=N_INPUTS)
            if sum(e) <= degree and e[DIRECTION_INDEX] <= 1]
    rows.sort(key=lambda e: (sum(e), tuple(-v for v in e)))
    return np.array(rows, dtype=np.int64)


class Polynomial(ForwardNet):
    """y = sum_m c_m prod_j xn_j^e_mj on z-scored inputs, for both outputs at once."""

    def __init__(self, degree: int = 1) -> None:
        super().__init__()
        self.degree = degree
        e = exponents(degree)
        self.register_buffer("exps", torch.as_tensor(e))
        self.register_buffer("coef", torch.zeros(len(e), N_OUTPUTS))
        self.register_buffer("ridge", torch.zeros(()))

    def architecture(self) -> dict[str, int | float | str]:
        return {"degree": self.degree}

    def design(self, xn: torch.Tensor) -> torch.Tensor:
        """(B, M) monomials of the normalised inputs."""
        powers = torch.stack([xn**k for k in range(self.degree + 1)], dim=-1)  # (B, 5, degree+1)
        cols = [powers[:, j, :][:, self.exps[:, j]] for j in range(N_INPUTS)]  # each (B, M)
        out = cols[0]
        for c in cols[1:]:
            out = out * c
        return out

    def core(self, xn: torch.Tensor, raw: torch.Tensor) -> torch.Tensor:
        return self.design(xn) @ self.coef

    def fit(self, x: np.ndarray, y: np.ndarray, x_val: np.ndarray, y_val: np.ndarray) -> dict[str, float]:
        """Normalise on (x, y), solve ridge for each RIDGE_GRID value, keep the best on validation (float64)."""
        self.set_normalisation(x, y)

        def phi(a: np.ndarray) -> np.ndarray:
            t = torch.as_tensor(a, dtype=torch.float64)
            xn = (t - self.x_mean.double()) / self.x_std.double()
            powers = torch.stack([xn**k for k in range(self.degree + 1)], dim=-1)
            cols = [powers[:, j, :][:, self.exps[:, j]] for j in range(N_INPUTS)]
            return np.prod(np.stack([c.numpy() for c in cols]), axis=0)

        a, a_val = phi(x), phi(x_val)
        yn = (y - self.y_mean.double().numpy()) / self.y_std.double().numpy()
        yv = (y_val - self.y_mean.double().numpy()) / self.y_std.double().numpy()
        gram, rhs = a.T @ a, a.T @ yn
        penalty = np.eye(len(gram))
        penalty[0, 0] = 0.0
        best = (np.inf, 0.0, np.zeros((len(gram), N_OUTPUTS)))
        for lam in RIDGE_GRID:
            coef = np.linalg.lstsq(gram + lam * len(a) * penalty, rhs, rcond=None)[0]
            err = float(np.mean(np.abs(a_val @ coef - yv))) if len(a_val) else float(lam)
            if err < best[0]:
                best = (err, lam, coef)
        self.coef.copy_(torch.as_tensor(best[2], dtype=torch.float32))
        self.ridge.fill_(best[1])
        return {"ridge": best[1], "val_mae_normalised": best[0]}
