"""Polynomial Chaos Expansion for the SNMPC: sample points, Hermite basis and the projection matrix.

Samples w_i of a d-dimensional standard normal are Hammersley points mapped through the inverse normal
CDF (``hammersley_normal``). The basis is the normalised probabilists' Hermite polynomials He_n(w)/sqrt(n!) of total degree
<= p (orthonormal under N(0, I)). With Phi_ik = phi_k(w_i), the least-squares projection A = pinv(Phi)
gives coefficients c = A f(w) of any function sampled at the points: E[f] = c_0, Var[f] = sum_{k>=1} c_k^2.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
from numpy.polynomial import hermite_e
from scipy.stats import norm, qmc

from asnmpc.errors import check_choice


POINT_SETS = ("hammersley", "hammersley-midpoint")


def hammersley_normal(n: int, d: int, points: str = "hammersley") -> np.ndarray:
    """n Hammersley points in d dimensions mapped to a standard normal, shape (n, d).

    ``hammersley`` (the authors' set): the first d - 1 coordinates are the radical inverses in the first
    primes (2, 3, ...) of the indices 4..n+3, the last is the grid (i + 1)/(n + 1), i = 0..n-1.
    ``hammersley-midpoint``: the first coordinate is (i + 1/2)/n, the rest the radical inverses of
    1..n. The authors' set is better conditioned (Phi's condition number 15 against 59 for n = 10, d = 3,
    degree 2), so an interpolating PCE inflates the variance of a non-polynomial function less.
    """
    check_choice("controller.mpc.pce_points", points, POINT_SETS)
    grid, skip = ((np.arange(n) + 1.0) / (n + 1), 4) if points == "hammersley" else ((np.arange(n) + 0.5) / n, 1)
    if d == 1:
        return norm.ppf(grid[:, None])
    halton = qmc.Halton(d=d - 1, scramble=False)
    halton.fast_forward(skip)  # index 0 is the origin, which maps to -inf
    u = np.column_stack([halton.random(n), grid]) if points == "hammersley" else np.column_stack([grid, halton.random(n)])
    return norm.ppf(u)


def multi_indices(d: int, degree: int) -> list[tuple[int, ...]]:
    """Exponent tuples of total degree <= ``degree`` in ``d`` variables, graded (constant first)."""
    out = [a for a in itertools.product(range(degree + 1), repeat=d) if sum(a) <= degree]
    return sorted(out, key=lambda a: (sum(a), tuple(-x for x in a)))


def hermite_basis(w: np.ndarray, indices: list[tuple[int, ...]]) -> np.ndarray:
    """Phi (n, L): Phi_ik = prod_j He_{a_kj}(w_ij) / sqrt(a_kj!)."""
    n, d = w.shape
    phi = np.ones((n, len(indices)))
    for k, a in enumerate(indices):
        for j, order in enumerate(a):
            if order:
                coef = np.zeros(order + 1)
                coef[order] = 1.0
                phi[:, k] *= hermite_e.hermeval(w[:, j], coef) / math.sqrt(math.factorial(order))
    return phi


@dataclass(frozen=True)
class Pce:
    """The SNMPC's PCE: ``w`` (n_s, d) sample points, ``A`` (L, n_s) projection, ``indices`` of the basis."""

    w: np.ndarray
    A: np.ndarray
    indices: tuple[tuple[int, ...], ...]

    @classmethod
    def build(cls, n_samples: int = 10, dim: int = 3, degree: int = 2, points: str = "hammersley") -> "Pce":
        w = hammersley_normal(n_samples, dim, points)
        idx = multi_indices(dim, degree)
        A = np.linalg.pinv(hermite_basis(w, idx))
        return cls(w=w, A=A, indices=tuple(idx))

    def mean_var(self, f_samples: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """E and Var of a function sampled at the points; ``f_samples`` has the samples on axis 0."""
        c = np.tensordot(self.A, f_samples, axes=(1, 0))
        return c[0], np.sum(c[1:] ** 2, axis=0)
