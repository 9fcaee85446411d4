"""A parallel-jaw gripper approaching top-down: its grasps of an object and the objects in its way.

Geometry (table frame, metres; ``docs/method.md``, Gripper, has the figure). A grasp of an
object is a *jaw axis* u = (cos θ, sin θ) (the direction the fingers close along; θ modulo π),
the footprint centre c it closes on, an *opening* o and the fingertips' height z_tip. In the
grasp's own axes (u, v = u turned by +90°) the hand is three vertical prisms, each reaching
up from its bottom without end (the hand comes down from above):

- finger 1: u ∈ [o/2, o/2 + t], v ∈ [−w_f/2, w_f/2], from z_tip up;
- finger 2: its mirror image, u ∈ [−o/2 − t, −o/2];
- the palm: u ∈ [−o/2 − t, o/2 + t], v as the fingers, from z_tip + L_f up,

with t the finger thickness, w_f its width and L_f its length. An object's 3-D box (its
footprint rectangle, from the table up to its height H) is *in the way* of the grasp when its
footprint, grown by the clearance on every side, overlaps a prism's footprint and H is above
that prism's bottom: the hand meets it on its way down to z_tip.

The object's width across the jaws at θ is the extent of its footprint rectangle (length L
along its yaw ψ, width W) along u, L·|cos(θ − ψ)| + W·|sin(θ − ψ)|; for a round object
(a cylinder or a sphere standing on the table) it is its diameter at every θ. A yaw is a grasp
when that width plus a margin on each side fits the maximum opening; the hand opens to exactly
that (width + 2·margin), so it sweeps no more than it must. The fingertips go down
min(H/2, L_f) from the object's top: z_tip = H − min(H/2, L_f).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

APPROACHES = ("top-down",)

#: Names of the hand's prisms, in the order of :meth:`Grasp.prisms`.
PRISMS = ("finger 1", "finger 2", "palm")


@dataclass(frozen=True)
class GripperParams:
    """The parallel-jaw gripper (configuration section ``[gripper]``; metres, degrees).

    Attributes
    ----------
    max_opening_m : float
        Widest opening of the jaws (0.085 m: a Robotiq 2F-85).
    finger_width_m : float
        Each finger's extent across the jaw axis (w_f).
    finger_thickness_m : float
        Each finger's extent along the jaw axis, outside the opening (t).
    finger_length_m : float
        Fingers' length below the palm (L_f); also the deepest the fingertips go below an
        object's top.
    opening_margin_m : float
        Free gap kept between each finger and the object when the hand comes down open.
    yaw_step_deg : float
        Grasp yaws tried: the object's own axis and every this many degrees from it (≤ 15).
    approach : str
        'top-down' (the only approach modelled).
    """

    max_opening_m: float = 0.085
    finger_width_m: float = 0.02
    finger_thickness_m: float = 0.01
    finger_length_m: float = 0.05
    opening_margin_m: float = 0.0025
    yaw_step_deg: float = 15.0
    approach: str = "top-down"

    def __post_init__(self) -> None:
        for name in ("max_opening_m", "finger_width_m", "finger_thickness_m", "finger_length_m"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"gripper.{name} must be finite and > 0, got {v}")
        if not (np.isfinite(self.opening_margin_m) and self.opening_margin_m >= 0):
            raise ValueError(f"gripper.opening_margin_m must be ≥ 0, got {self.opening_margin_m}")
        if not (np.isfinite(self.yaw_step_deg) and 0 < self.yaw_step_deg <= 15):
            raise ValueError(f"gripper.yaw_step_deg must be in (0, 15], got {self.yaw_step_deg}")
        if self.approach not in APPROACHES:
            raise ValueError(f"gripper.approach must be 'top-down', got {self.approach!r}")

    @property
    def widest_object_m(self) -> float:
        """The widest object (across the jaws) a grasp takes: max opening less both margins."""
        return self.max_opening_m - 2 * self.opening_margin_m

    def to_dict(self) -> dict[str, Any]:
        return {
            "max_opening_m": self.max_opening_m,
            "finger_width_m": self.finger_width_m,
            "finger_thickness_m": self.finger_thickness_m,
            "finger_length_m": self.finger_length_m,
            "opening_margin_m": self.opening_margin_m,
            "yaw_step_deg": self.yaw_step_deg,
            "approach": self.approach,
        }


@dataclass(frozen=True)
class Grasp:
    """One top-down grasp of one object (table frame, metres, radians).

    ``yaw_rad`` is the jaw axis u in (−π/2, π/2]; ``width_m`` the object's extent along it;
    ``center_xy_m`` the footprint centre the jaws close on.
    """

    row: int
    yaw_rad: float
    width_m: float
    opening_m: float
    center_xy_m: tuple[float, float]
    z_tip_m: float
    finger_width_m: float
    finger_thickness_m: float
    finger_length_m: float

    def prisms(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The hand's three prisms (:data:`PRISMS`): centres (3, 2), half-sizes (3, 2) along
        (u, v), bottoms (3,) (each reaches up without end), table frame."""
        u = np.array([np.cos(self.yaw_rad), np.sin(self.yaw_rad)])
        c = np.asarray(self.center_xy_m, dtype=np.float64)
        o2, t, hw = self.opening_m / 2, self.finger_thickness_m, self.finger_width_m / 2
        centres = np.stack([c + (o2 + t / 2) * u, c - (o2 + t / 2) * u, c])
        halves = np.array([[t / 2, hw], [t / 2, hw], [o2 + t, hw]])
        bottoms = np.array([self.z_tip_m, self.z_tip_m, self.z_tip_m + self.finger_length_m])
        return centres, halves, bottoms

    def hand_half_extents_m(self) -> tuple[float, float]:
        """Half-sizes (along u, along v) of the hand's whole footprint rectangle."""
        return self.opening_m / 2 + self.finger_thickness_m, self.finger_width_m / 2

    def moved(self, center_xy_m: tuple[float, float], dyaw_rad: float) -> Grasp:
        """The same grasp on the object after it moved to ``center_xy_m`` and turned by
        ``dyaw_rad`` (where the hand sets it down)."""
        return Grasp(
            self.row,
            wrap_half_pi(self.yaw_rad + dyaw_rad),
            self.width_m,
            self.opening_m,
            (float(center_xy_m[0]), float(center_xy_m[1])),
            self.z_tip_m,
            self.finger_width_m,
            self.finger_thickness_m,
            self.finger_length_m,
        )

    def to_dict(self) -> dict[str, Any]:
        """The plan's grasp record: jaw yaw, opening, fingertip height and the three prisms
        (``docs/artifacts.md``)."""
        centres, halves, bottoms = self.prisms()
        boxes = [
            {
                "name": name,
                "center_table_m": [float(centres[k, 0]), float(centres[k, 1])],
                "size_m": [float(2 * halves[k, 0]), float(2 * halves[k, 1])],
                "yaw_rad": float(self.yaw_rad),
                "z_min_m": float(bottoms[k]),
            }
            for k, name in enumerate(PRISMS)
        ]
        return {
            "yaw_rad": float(self.yaw_rad),
            "width_m": float(self.width_m),
            "opening_m": float(self.opening_m),
            "z_tip_table_m": float(self.z_tip_m),
            "finger_boxes": boxes,
        }


def wrap_half_pi(angle: float) -> float:
    """An axis direction (period π) folded into (−π/2, π/2]."""
    a = (float(angle) + np.pi / 2) % np.pi - np.pi / 2
    return a if a != -np.pi / 2 else np.pi / 2


def width_across(
    theta_rad: np.ndarray | float, *, yaw_rad: float, size_m: np.ndarray, round_: bool
) -> np.ndarray:
    """The object's width along the jaw axis θ: its footprint rectangle's extent along it
    (length ``size_m[0]`` along ``yaw_rad``, width ``size_m[1]``), or its diameter when round."""
    th = np.asarray(theta_rad, dtype=np.float64)
    L, W = float(size_m[0]), float(size_m[1])
    if round_:
        return np.full(th.shape, max(L, W))
    d = th - yaw_rad
    return L * np.abs(np.cos(d)) + W * np.abs(np.sin(d))


def grasp_yaws(yaw_rad: float, step_deg: float) -> np.ndarray:
    """Jaw axes tried on an object: its own axis and every ``step_deg`` from it, over half a
    turn (the object's width axis, 90° on, is among them when 90 is a multiple of the step)."""
    n = max(round(180.0 / step_deg), 1)
    return np.array([wrap_half_pi(yaw_rad + k * np.pi / n) for k in range(n)])


def grasp_at(
    row: int,
    *,
    center_xy_m: np.ndarray | tuple[float, float],
    yaw_rad: float,
    width_m: float,
    height_m: float,
    gripper: GripperParams,
) -> Grasp:
    """The grasp of an object ``width_m`` wide along the jaw axis ``yaw_rad`` (in (−π/2, π/2])
    and ``height_m`` tall: opened by the margins on both sides (at most the maximum opening),
    the fingertips min(H/2, L_f) below its top."""
    return Grasp(
        row,
        float(yaw_rad),
        float(width_m),
        min(float(width_m) + 2 * gripper.opening_margin_m, gripper.max_opening_m),
        (float(center_xy_m[0]), float(center_xy_m[1])),
        float(height_m) - min(float(height_m) / 2, gripper.finger_length_m),
        gripper.finger_width_m,
        gripper.finger_thickness_m,
        gripper.finger_length_m,
    )


def grasps_of(
    row: int,
    *,
    center_xy_m: np.ndarray,
    yaw_rad: float,
    size_m: np.ndarray,
    round_: bool,
    gripper: GripperParams,
) -> tuple[list[Grasp], float]:
    """Every top-down grasp of one object that fits the opening, and its narrowest width.

    Returns
    -------
    grasps : list of Grasp
        In the order of :func:`grasp_yaws`; empty when the object is too wide at every yaw.
    narrowest_m : float
        Its smallest width across the jaws over the yaws tried (for the reason it can't be
        grasped).
    """
    yaws = grasp_yaws(yaw_rad, gripper.yaw_step_deg)
    widths = width_across(yaws, yaw_rad=yaw_rad, size_m=size_m, round_=round_)
    out = [
        grasp_at(
            row,
            center_xy_m=center_xy_m,
            yaw_rad=float(th),
            width_m=float(w),
            height_m=float(size_m[2]),
            gripper=gripper,
        )
        for th, w in zip(yaws, widths, strict=True)
        if w <= gripper.widest_object_m + 1e-12
    ]
    return out, float(widths.min())


def _axes(yaw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit axes (…, 2) of rectangles at ``yaw``: along and across."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.stack([c, s], axis=-1), np.stack([-s, c], axis=-1)


def _sat_gaps(
    c1: np.ndarray, h1: np.ndarray, yaw1: np.ndarray, c2: np.ndarray, h2: np.ndarray,
    yaw2: np.ndarray,
) -> np.ndarray:  # fmt: skip
    """Separating-axis gaps of rectangle pairs, broadcast: centres and half-sizes (…, 2), yaws
    (…); see :func:`rect_gaps_m`."""
    u1, v1 = _axes(yaw1)
    u2, v2 = _axes(yaw2)
    d = c2 - c1
    best = None
    for n in (u1, v1, u2, v2):
        r1 = h1[..., 0] * np.abs(np.einsum("...k,...k->...", u1, n))
        r1 = r1 + h1[..., 1] * np.abs(np.einsum("...k,...k->...", v1, n))
        r2 = h2[..., 0] * np.abs(np.einsum("...k,...k->...", u2, n))
        r2 = r2 + h2[..., 1] * np.abs(np.einsum("...k,...k->...", v2, n))
        g = np.abs(np.einsum("...k,...k->...", d, n)) - r1 - r2
        best = g if best is None else np.maximum(best, g)
    return best


def rect_gaps_m(
    c1: np.ndarray,
    h1: np.ndarray,
    yaw1: float,
    c2: np.ndarray,
    h2: np.ndarray,
    yaw2: np.ndarray,
) -> np.ndarray:
    """Separating-axis gap of one rectangle against many: (J,) float64, metres.

    ``c1`` (2,), ``h1`` (2,) half-sizes along its yaw ``yaw1``; ``c2`` (J, 2), ``h2`` (J, 2),
    ``yaw2`` (J,). The largest gap between the two rectangles' projections over the four edge
    normals: > 0 iff they are disjoint (then a lower bound of their distance, exact where a
    face normal separates them), ≤ 0 iff they overlap (minus the least penetration).
    """
    c2 = np.asarray(c2, dtype=np.float64).reshape(-1, 2)
    if len(c2) == 0:
        return np.zeros(0)
    return _sat_gaps(
        np.asarray(c1, dtype=np.float64)[None, :],
        np.asarray(h1, dtype=np.float64)[None, :],
        np.full(1, float(yaw1)),
        c2,
        np.asarray(h2, dtype=np.float64).reshape(-1, 2),
        np.asarray(yaw2, dtype=np.float64).reshape(-1),
    )


@dataclass(frozen=True)
class Boxes:
    """The objects' 3-D boxes as the hand sees them: footprint centres (N, 2), yaws (N,),
    half-sizes (N, 2) (length, width), heights (N,), table frame."""

    centers_xy_m: np.ndarray
    yaws_rad: np.ndarray
    half_sizes_m: np.ndarray
    heights_m: np.ndarray


def sweep_gaps_m(grasp: Grasp, boxes: Boxes) -> tuple[np.ndarray, np.ndarray]:
    """How far each object's box keeps from the hand on its way down to ``grasp``.

    Returns
    -------
    gap_m : ndarray, (N,) float64
        The smallest separating-axis gap (:func:`rect_gaps_m`) between the object's footprint
        and the footprint of a prism whose bottom lies below the object's top; +inf when every
        prism stays above it. The grasped object's own row is +inf.
    prism : ndarray, (N,) int
        Which prism (:data:`PRISMS`) gives that gap; −1 where none.
    """
    gap, which = sweeps_gaps_m([grasp], boxes)
    return gap[0], which[0]


def sweeps_gaps_m(grasps: list[Grasp], boxes: Boxes) -> tuple[np.ndarray, np.ndarray]:
    """:func:`sweep_gaps_m` of many grasps at once: (G, N) gaps and (G, N) prisms."""
    n, k = len(boxes.heights_m), len(grasps)
    if k == 0 or n == 0:
        return np.full((k, n), np.inf), np.full((k, n), -1)
    parts = [g.prisms() for g in grasps]
    centres = np.stack([p[0] for p in parts])[:, :, None, :]  # (G, 3, 1, 2)
    halves = np.stack([p[1] for p in parts])[:, :, None, :]
    bottoms = np.stack([p[2] for p in parts])[:, :, None]  # (G, 3, 1)
    yaws = np.array([g.yaw_rad for g in grasps])[:, None, None]  # (G, 1, 1)
    g3 = _sat_gaps(
        centres,
        halves,
        np.broadcast_to(yaws, (k, 3, 1)),
        boxes.centers_xy_m[None, None],
        boxes.half_sizes_m[None, None],
        boxes.yaws_rad[None, None],
    )  # (G, 3, N)
    g3 = np.where(boxes.heights_m[None, None, :] > bottoms, g3, np.inf)
    # a finger before the palm on a tie (they share their outer edges)
    g3[:, 2] = np.where(g3[:, 2] < np.minimum(g3[:, 0], g3[:, 1]) - 1e-12, g3[:, 2], np.inf)
    which = np.argmin(g3, axis=1)
    gap = np.take_along_axis(g3, which[:, None, :], axis=1)[:, 0]
    which = np.where(np.isfinite(gap), which, -1)
    for i, gr in enumerate(grasps):
        if 0 <= gr.row < n:
            gap[i, gr.row] = np.inf
            which[i, gr.row] = -1
    return gap, which


def ways_of(
    grasps: list[Grasp], boxes: Boxes, *, clearance_m: float
) -> list[list[tuple[int, str]]]:
    """:func:`in_the_way` of many grasps at once."""
    return ways_from_gaps(*sweeps_gaps_m(grasps, boxes), clearance_m=clearance_m)


def ways_from_gaps(
    gap: np.ndarray, which: np.ndarray, *, clearance_m: float
) -> list[list[tuple[int, str]]]:
    """:func:`ways_of` from :func:`sweeps_gaps_m`'s (G, N) gaps and prisms."""
    out = []
    for i in range(len(gap)):
        rows = np.flatnonzero(gap[i] < clearance_m)
        rows = rows[np.argsort(gap[i, rows], kind="stable")]
        out.append([(int(r), PRISMS[int(which[i, r])]) for r in rows])
    return out


def in_the_way(grasp: Grasp, boxes: Boxes, *, clearance_m: float) -> list[tuple[int, str]]:
    """The rows whose box comes within ``clearance_m`` of the hand on its way down (the grasped
    object excluded), each with the prism it meets, nearest first."""
    return ways_of([grasp], boxes, clearance_m=clearance_m)[0]
