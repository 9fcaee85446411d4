"""The placement checker shared by every placement method (so the comparison is fair).

A placement of the moved object (its ellipse El_m at centre p and yaw ψ) is *valid* when

1. El_m is clear of every other object's ellipse by at least ``clearance_m``;
2. El_m lies inside the workspace rectangle [xmin, xmax] × [ymin, ymax] and, when the
   workspace is a polygon (the default: the board shrunk by a clearance), inside that polygon
   too (exact, :mod:`ecgrasp.place.workspace_polygon`; the rectangle is then its bounding box);
3. p is at least ``dt_m`` from the target's centre (so the object no longer interferes);
4. El_m is clear by ``clearance_m`` of every *keep-out* ellipse: the hand's way down to the
   target's chosen grasp and to every later pick (``--interference gripper``; each the
   circumscribed ellipse of the hand's footprint rectangle, :mod:`ecgrasp.place.gripper`).
   They are obstacles of the mask like the other footprints, without a field.

Separation of two ellipses. For convex sets A, B with support functions h_A, h_B (about their
centres c_A, c_B) the gap along a unit direction d is g(d) = d·(c_B − c_A) − h_A(d) − h_B(d), and
the distance between disjoint sets is max over d of g(d) (separating axis theorem; negative when
they overlap). For an ellipse h(d) = √(dᵀ Q d), Q = R diag(a², b²) Rᵀ. Every g(d) is a lower bound
of that maximum, so a sampled maximum never over-states a clearance:

- :func:`separation_m` samples 720 directions then refines the best by golden-section search
  (error far below 1 µm for table-top ellipses);
- :func:`feasible_mask` (the grid used by the searches, :mod:`ecgrasp.place.feasible`) tests 144
  directions, i.e. a circumscribed 144-gon of the Minkowski sum: it may reject a centre up to
  ~2.4e-4·(a_m + a_r) inside the true free space (< 0.1 mm here) but never accepts an overlapping
  one, and anything it accepts :func:`check_placement` accepts too (144 divides 720).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ecgrasp.field.ellipse import Ellipse
from ecgrasp.place.feasible import PreparedObstacles as PreparedObstacles
from ecgrasp.place.feasible import feasible_mask as feasible_mask
from ecgrasp.place.feasible import feasible_points as feasible_points
from ecgrasp.place.feasible import prepare_obstacles as prepare_obstacles
from ecgrasp.place.workspace_polygon import as_polygon, ellipses_inside
from ecgrasp.place.workspace_polygon import grid_inside as grid_inside

_CHECK_DIRECTIONS = 720


@dataclass(frozen=True)
class PlacementConstraints:
    """The hard constraints of a placement.

    Attributes
    ----------
    workspace_table_m : tuple of 4 floats
        (xmin, ymin, xmax, ymax) of the manipulator's workspace Wm, table frame, metres.
    target_center_m : tuple of 2 floats
        Target centre (x, y), table frame.
    dt_m : float
        Dt: minimum distance of the placed centre from the target's centre.
    clearance_m : float
        Minimum gap between the placed footprint and every other footprint.
    workspace_polygon_table_m : tuple of (x, y) tuples, optional
        The workspace as a simple polygon (K ≥ 3 vertices, table frame, metres; any sequence
        or (K, 2) array is accepted and stored as a tuple); the footprint must lie inside it
        as well as inside ``workspace_table_m`` (then normally its bounding box). None: the
        rectangle alone.
    workspace_polygon_slack_m : float
        Loosens the polygon test so that every centre within this distance of a valid one
        passes (the search's relaxed mask); 0 for the real constraint.
    keep_out : tuple of Ellipse
        Regions the footprint must keep ``clearance_m`` from besides the other footprints
        (constraint 4); empty by default.
    keep_out_names : tuple of str
        What each keep-out is, for the reason of a failed check.
    """

    workspace_table_m: tuple[float, float, float, float]
    target_center_m: tuple[float, float]
    dt_m: float
    clearance_m: float
    workspace_polygon_table_m: tuple[tuple[float, float], ...] | None = None
    workspace_polygon_slack_m: float = 0.0
    keep_out: tuple[Ellipse, ...] = ()
    keep_out_names: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        poly = self.workspace_polygon_table_m
        if poly is not None and not isinstance(poly, tuple):
            P = as_polygon(poly, name="workspace_polygon_table_m")
            object.__setattr__(
                self,
                "workspace_polygon_table_m",
                tuple((float(x), float(y)) for x, y in P),
            )

    def polygon(self) -> np.ndarray | None:
        """The workspace polygon as a (K, 2) float64 array, or None."""
        if self.workspace_polygon_table_m is None:
            return None
        return np.asarray(self.workspace_polygon_table_m, dtype=np.float64)


@dataclass(frozen=True)
class PlacementCheck:
    """Result of :func:`check_placement`.

    ``clearance_m`` is the smallest gap to another footprint (inf when there is none), ``reason``
    names the first violated constraint or is None when ``ok``.
    """

    ok: bool
    reason: str | None
    clearance_m: float
    nearest_index: int | None


def _support_at_angles(Q: np.ndarray, theta: np.ndarray) -> np.ndarray:
    c, s = np.cos(theta), np.sin(theta)
    return np.sqrt(np.maximum(Q[0, 0] * c * c + 2 * Q[0, 1] * c * s + Q[1, 1] * s * s, 0.0))


def separations_m(moved: Ellipse, others: Sequence[Ellipse]) -> np.ndarray:
    """Signed separation of ``moved`` from each of ``others``: (J,) float64, metres.

    Their distance when disjoint, ≤ 0 when they overlap; a lower bound of the exact value (see
    the module docstring), within ~1e-9 m of it.
    """
    if not others:
        return np.zeros(0)
    Q1 = moved.shape_matrix()
    Q2 = np.stack([e.shape_matrix() for e in others])  # (J, 2, 2)
    dc = np.array([e.center_m for e in others]) - moved.center  # (J, 2)

    def gap(theta: np.ndarray) -> np.ndarray:  # theta (J, T) -> (J, T)
        c, s = np.cos(theta), np.sin(theta)
        h1 = np.sqrt(np.maximum(Q1[0, 0] * c * c + 2 * Q1[0, 1] * c * s + Q1[1, 1] * s * s, 0))
        q = Q2[:, :, :, None]
        h2 = np.sqrt(
            np.maximum(q[:, 0, 0] * c * c + 2 * q[:, 0, 1] * c * s + q[:, 1, 1] * s * s, 0)
        )
        return c * dc[:, :1] + s * dc[:, 1:] - h1 - h2

    J = len(others)
    theta = np.broadcast_to(
        2 * np.pi * np.arange(_CHECK_DIRECTIONS) / _CHECK_DIRECTIONS, (J, _CHECK_DIRECTIONS)
    )
    g = gap(theta)
    k = np.argmax(g, axis=1)
    best = g[np.arange(J), k]
    centre = theta[np.arange(J), k]
    half = 2 * np.pi / _CHECK_DIRECTIONS
    # Two rounds of dense resampling around the best direction (bracket ±1 sample, then ±1/32).
    for _ in range(2):
        t = centre[:, None] + np.linspace(-half, half, 65)[None, :]
        gt = gap(t)
        kk = np.argmax(gt, axis=1)
        val = gt[np.arange(J), kk]
        better = val > best
        best = np.where(better, val, best)
        centre = np.where(better, t[np.arange(J), kk], centre)
        half /= 32
    return best


def separation_m(e1: Ellipse, e2: Ellipse) -> float:
    """Signed separation of two ellipses: their distance when disjoint, ≤ 0 when they overlap.

    A lower bound of the exact value (see the module docstring), within ~1e-9 m of it.
    """
    return float(separations_m(e1, [e2])[0])


def inside_workspace(
    ellipse: Ellipse,
    workspace_table_m: Sequence[float],
    polygon_m: np.ndarray | Sequence[Sequence[float]] | None = None,
) -> bool:
    """Whether the ellipse lies inside the (xmin, ymin, xmax, ymax) rectangle and, when
    ``polygon_m`` ((K, 2) table frame, metres) is given, inside that polygon (both exact)."""
    xmin, ymin, xmax, ymax = workspace_table_m
    ex, ey = ellipse.half_extents()
    x, y = ellipse.center_m
    if not (xmin + ex <= x <= xmax - ex and ymin + ey <= y <= ymax - ey):
        return False
    if polygon_m is None:
        return True
    return bool(
        ellipses_inside(
            ellipse.center[None, :],
            semi_axes_m=ellipse.semi_axes_m,
            yaw_rad=ellipse.yaw_rad,
            polygon_m=np.asarray(polygon_m, dtype=np.float64),
        )[0]
    )


def check_placement(
    moved: Ellipse,
    others: Sequence[Ellipse],
    constraints: PlacementConstraints,
    *,
    tolerance_m: float = 1e-6,
) -> PlacementCheck:
    """Check the three hard constraints for the moved footprint ``moved`` (at its new pose).

    Parameters
    ----------
    moved : Ellipse
        The moved object's ellipse at the candidate centre and yaw.
    others : sequence of Ellipse
        Every other object's footprint at its current pose (target included).
    constraints : PlacementConstraints
    tolerance_m : float
        Slack on the clearance and Dt tests, absorbing the refinement's floating-point error.
    """
    gaps = separations_m(moved, others)
    clearance = float(gaps.min()) if len(gaps) else float("inf")
    nearest = int(np.argmin(gaps)) if len(gaps) else None
    if len(gaps) and clearance < constraints.clearance_m - tolerance_m:
        return PlacementCheck(
            False,
            f"footprint is {clearance:.4f} m from another object's, less than the clearance "
            f"{constraints.clearance_m:.4f} m",
            clearance,
            nearest,
        )
    if not inside_workspace(moved, constraints.workspace_table_m, constraints.polygon()):
        return PlacementCheck(False, "footprint is not inside the workspace", clearance, nearest)
    if constraints.keep_out:
        kgaps = separations_m(moved, list(constraints.keep_out))
        k = int(np.argmin(kgaps))
        if kgaps[k] < constraints.clearance_m - tolerance_m:
            names = constraints.keep_out_names
            what = names[k] if k < len(names) else f"keep-out region {k + 1}"
            return PlacementCheck(
                False,
                f"footprint is {kgaps[k]:.4f} m from {what}, less than the clearance "
                f"{constraints.clearance_m:.4f} m",
                clearance,
                nearest,
            )
    d = float(np.hypot(*(moved.center - np.asarray(constraints.target_center_m))))
    if d < constraints.dt_m - tolerance_m:
        return PlacementCheck(
            False,
            f"centre is {d:.4f} m from the target, less than Dt = {constraints.dt_m:.4f} m",
            clearance,
            nearest,
        )
    return PlacementCheck(True, None, clearance, nearest)
