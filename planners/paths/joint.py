"""Joint-space paths f(u) of seed §2.5 (eqs. 2.37-2.39).

Every path here is a finite Fourier series per joint,
    f_i(u) = c_i + sum_k A_ik cos(w_ik u) + B_ik sin(w_ik u),   w_ik = 2 pi n_ik,
so f', f'', f''' are analytic (used by the chain rule eqs. 2.8-2.10).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rtcore.contracts.kernels import kernel

DEG = np.pi / 180.0


@kernel
def fourier_path_eval(offset, omega, a_cos, b_sin, u, out):
    """Write f(u), f'(u), f''(u), f'''(u) into out[0:4, 0:n] (out is (4, n), preallocated)."""
    n, m = omega.shape
    for i in range(n):
        f0 = offset[i]
        f1 = 0.0
        f2 = 0.0
        f3 = 0.0
        for k in range(m):
            w = omega[i, k]
            if w == 0.0:
                continue
            c = np.cos(w * u)
            s = np.sin(w * u)
            a = a_cos[i, k]
            b = b_sin[i, k]
            f0 += a * c + b * s
            f1 += w * (b * c - a * s)
            f2 += -w * w * (a * c + b * s)
            f3 += w * w * w * (a * s - b * c)
        out[0, i] = f0
        out[1, i] = f1
        out[2, i] = f2
        out[3, i] = f3


@dataclass(frozen=True)
class FourierPath:
    """A periodic joint path with period 1 in u (one revolution per unit of u)."""

    name: str
    offset: np.ndarray  # (n,)
    omega: np.ndarray  # (n, m) angular frequencies in rad per unit u
    a_cos: np.ndarray  # (n, m)
    b_sin: np.ndarray  # (n, m)

    @property
    def n_joints(self) -> int:
        return self.offset.shape[0]

    def evaluate(self, u: float, out: np.ndarray | None = None) -> np.ndarray:
        """(4, n) array: rows f, f', f'', f''' at u."""
        if out is None:
            out = np.empty((4, self.n_joints))
        fourier_path_eval(self.offset, self.omega, self.a_cos, self.b_sin, float(u), out)
        return out

    def sample(self, u: np.ndarray) -> np.ndarray:
        """(len(u), 4, n) derivatives along an array of u (offline use)."""
        u = np.asarray(u, dtype=float)
        res = np.empty((u.size, 4, self.n_joints))
        for j, uj in enumerate(u.ravel()):
            fourier_path_eval(self.offset, self.omega, self.a_cos, self.b_sin, uj, res[j])
        return res


def _build(name, offset, terms):
    """terms: per joint a list of (n_harmonic, A_cos, B_sin)."""
    m = max(len(t) for t in terms)
    n = len(terms)
    omega = np.zeros((n, m))
    a = np.zeros((n, m))
    b = np.zeros((n, m))
    for i, ti in enumerate(terms):
        for k, (h, ak, bk) in enumerate(ti):
            omega[i, k] = 2.0 * np.pi * h
            a[i, k] = ak
            b[i, k] = bk
    return FourierPath(name, np.asarray(offset, dtype=float), omega, a, b)


def path1(theta10=8.0 * DEG, theta20=3.0 * DEG, a=25.0 * DEG) -> FourierPath:
    """Eq. 2.37: a circle in joint space."""
    return _build("path1", [theta10, theta20], [[(1, a, 0.0)], [(1, 0.0, a)]])


def path2(theta10=8.0 * DEG, theta20=3.0 * DEG, a=25.0 * DEG, b=1.0 * DEG) -> FourierPath:
    """Eq. 2.38: the circle plus a third harmonic of amplitude b (larger f''')."""
    return _build("path2", [theta10, theta20], [[(1, a, 0.0), (3, b, 0.0)], [(1, 0.0, a), (3, 0.0, b)]])


def path3(theta10=8.0 * DEG, theta20=3.0 * DEG, a=20.0 * DEG) -> FourierPath:
    """Eq. 2.39: a 1:2 Lissajous figure-eight (largest f''')."""
    return _build("path3", [theta10, theta20], [[(1, a, 0.0)], [(2, 0.0, a)]])


PATHS = {"path1": path1, "path2": path2, "path3": path3}


def make_path(name: str, **kw) -> FourierPath:
    try:
        factory = PATHS[name]
    except KeyError:
        raise ValueError(f"unknown path {name!r}; expected one of {sorted(PATHS)}") from None
    return factory(**{k: float(v) for k, v in kw.items()})
