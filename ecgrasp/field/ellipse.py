"""The footprint ellipse El of an object and its elliptical cone ρ(p).

For an ellipse with centre c, semi-axes a ≥ b and yaw ψ (direction of the major axis in the
table frame), a table point p has coordinates (u, v) = R(−ψ)(p − c) in the ellipse's own frame and

    ρ(p) = √((u/a)² + (v/b)²)

(the elliptical cone z = ρ(p) of the paper: ρ = 1 on El, ρ < 1 inside, and its level sets ρ = s are
the copies of El scaled by s about c, i.e. the ellipses of the same centre and eccentricity).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np


@dataclass(frozen=True)
class Ellipse:
    """An object's footprint ellipse in the table plane.

    Attributes
    ----------
    center_m : tuple of float
        (x, y) centre in the table frame, metres.
    semi_axes_m : tuple of float
        (a, b), a ≥ b > 0, metres.
    yaw_rad : float
        Direction of the major axis in the table frame, radians.
    """

    center_m: tuple[float, float]
    semi_axes_m: tuple[float, float]
    yaw_rad: float

    def __post_init__(self) -> None:
        a, b = (float(s) for s in self.semi_axes_m)
        if not (np.isfinite(a) and np.isfinite(b) and a > 0 and b > 0):
            raise ValueError(f"ellipse semi-axes must be finite and > 0, got ({a}, {b})")
        if not all(np.isfinite(self.center_m)) or not np.isfinite(self.yaw_rad):
            raise ValueError(
                f"ellipse centre/yaw must be finite, got {self.center_m}, {self.yaw_rad}"
            )

    @classmethod
    def from_rectangle(
        cls, center_m: tuple[float, float], half_sides_m: tuple[float, float], yaw_rad: float
    ) -> Ellipse:
        """Minimum circumscribed ellipse of a rectangle with half-sides (l, w): a = √2·l, b = √2·w.

        The half-sides are sorted so that a ≥ b; if w > l the yaw turns by π/2.
        """
        l, w = (float(s) for s in half_sides_m)
        if w > l:
            l, w, yaw_rad = w, l, yaw_rad + np.pi / 2
        return cls(tuple(center_m), (np.sqrt(2.0) * l, np.sqrt(2.0) * w), float(yaw_rad))

    @property
    def a(self) -> float:
        return float(self.semi_axes_m[0])

    @property
    def b(self) -> float:
        return float(self.semi_axes_m[1])

    @property
    def center(self) -> np.ndarray:
        """(2,) float64 centre, table frame, metres."""
        return np.asarray(self.center_m, dtype=np.float64)

    def moved(self, center_m: tuple[float, float], yaw_rad: float | None = None) -> Ellipse:
        """The same ellipse at another centre (and optionally another yaw)."""
        return Ellipse(
            (float(center_m[0]), float(center_m[1])),
            self.semi_axes_m,
            self.yaw_rad if yaw_rad is None else float(yaw_rad),
        )

    def quadratic_form(self) -> np.ndarray:
        """(2, 2) matrix M with ρ(p)² = (p − c)ᵀ M (p − c)."""
        return self._forms[0]

    def shape_matrix(self) -> np.ndarray:
        """(2, 2) matrix Q = R diag(a², b²) Rᵀ; the support function is h(d) = √(dᵀ Q d)."""
        return self._forms[1]

    @cached_property
    def _forms(self) -> tuple[np.ndarray, np.ndarray]:
        c, s = np.cos(self.yaw_rad), np.sin(self.yaw_rad)
        a2, b2 = self.a**2, self.b**2
        M = np.array([[c * c / a2 + s * s / b2, c * s * (1 / a2 - 1 / b2)], [0.0, 0.0]])
        M[1, 0] = M[0, 1]
        M[1, 1] = s * s / a2 + c * c / b2
        Q = np.array([[c * c * a2 + s * s * b2, c * s * (a2 - b2)], [0.0, 0.0]])
        Q[1, 0] = Q[0, 1]
        Q[1, 1] = s * s * a2 + c * c * b2
        M.flags.writeable = False
        Q.flags.writeable = False
        return M, Q

    def local(self, points_m: np.ndarray) -> np.ndarray:
        """(..., 2) coordinates (u, v) of (..., 2) table points in the ellipse's own frame."""
        d = np.asarray(points_m, dtype=np.float64) - self.center
        c, s = np.cos(self.yaw_rad), np.sin(self.yaw_rad)
        return np.stack([c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1]], axis=-1)

    def rho(self, points_m: np.ndarray) -> np.ndarray:
        """ρ(p) = √((u/a)² + (v/b)²) of (..., 2) table points; shape (...), float64."""
        uv = self.local(points_m)
        return np.sqrt((uv[..., 0] / self.a) ** 2 + (uv[..., 1] / self.b) ** 2)

    def support(self, directions: np.ndarray) -> np.ndarray:
        """Support function about the centre, h(d) = max over El of d·(x − c) = √(dᵀ Q d).

        Parameters
        ----------
        directions : ndarray, shape (K, 2)
            Unit directions in the table frame.

        Returns
        -------
        ndarray, shape (K,), metres.
        """
        d = np.asarray(directions, dtype=np.float64)
        Q = self.shape_matrix()
        return np.sqrt(np.einsum("ki,ij,kj->k", d, Q, d))

    def half_extents(self, yaw_rad: float | None = None) -> tuple[float, float]:
        """Half-extents (ex, ey) of El's axis-aligned bounding box (at ``yaw_rad`` if given)."""
        psi = self.yaw_rad if yaw_rad is None else yaw_rad
        c, s = np.cos(psi), np.sin(psi)
        return (
            float(np.sqrt((self.a * c) ** 2 + (self.b * s) ** 2)),
            float(np.sqrt((self.a * s) ** 2 + (self.b * c) ** 2)),
        )

    def boundary(self, n: int = 64, *, scale: float = 1.0) -> np.ndarray:
        """(n, 2) points on the level ellipse ρ = ``scale`` (counter-clockwise), table frame."""
        t = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
        u = scale * self.a * np.cos(t)
        v = scale * self.b * np.sin(t)
        c, s = np.cos(self.yaw_rad), np.sin(self.yaw_rad)
        return np.stack([self.center_m[0] + c * u - s * v, self.center_m[1] + s * u + c * v], -1)
