"""Clearance between object footprints (oriented rectangles and circles) on the table."""

from __future__ import annotations

import math

import numpy as np

from ecgrasp.simulate.scene import Footprint


def _point_segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    ab = b - a
    t = np.clip(np.dot(p - a, ab) / max(np.dot(ab, ab), 1e-300), 0.0, 1.0)
    return float(np.linalg.norm(p - (a + t * ab)))


def _rect_signed_distance(p: np.ndarray, rect: Footprint) -> float:
    """Signed distance from point ``p`` to a rectangle (negative inside)."""
    c, s = math.cos(rect.yaw_rad), math.sin(rect.yaw_rad)
    d = p - np.asarray(rect.center_xy_m)
    local = np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1]])
    q = np.abs(local) - np.array([rect.length_m / 2, rect.width_m / 2])
    outside = float(np.linalg.norm(np.maximum(q, 0.0)))
    inside = float(min(max(q[0], q[1]), 0.0))
    return outside + inside


def _rect_rect(a: Footprint, b: Footprint) -> float:
    ca, cb = a.corners_m(), b.corners_m()
    # Separating-axis test on the four edge normals; overlap -> minus the penetration depth.
    min_overlap = math.inf
    separated = False
    for yaw in (a.yaw_rad, b.yaw_rad):
        for axis in (
            np.array([math.cos(yaw), math.sin(yaw)]),
            np.array([-math.sin(yaw), math.cos(yaw)]),
        ):
            pa, pb = ca @ axis, cb @ axis
            overlap = min(pa.max(), pb.max()) - max(pa.min(), pb.min())
            if overlap < 0:
                separated = True
            min_overlap = min(min_overlap, overlap)
    if not separated:
        return -float(min_overlap)
    best = math.inf
    for P, Q in ((ca, cb), (cb, ca)):
        for p in P:
            for k in range(4):
                best = min(best, _point_segment_distance(p, Q[k], Q[(k + 1) % 4]))
    return best


def footprint_distance(a: Footprint, b: Footprint) -> float:
    """Clearance between two footprints, metres.

    Returns the exact gap (≥ 0, 0 = touching) when they are apart; a negative number (minus
    a penetration depth) when they overlap.
    """
    if a.kind == "circle" and b.kind == "circle":
        d = math.dist(a.center_xy_m, b.center_xy_m)
        return d - a.radius_m - b.radius_m
    if a.kind == "circle":
        a, b = b, a
    if b.kind == "circle":
        return _rect_signed_distance(np.asarray(b.center_xy_m), a) - b.radius_m
    return _rect_rect(a, b)


def footprint_inside(fp: Footprint, rect_m: tuple[float, float, float, float], *, margin_m=0.0):
    """Whether a footprint lies inside an axis-aligned rectangle (xmin, ymin, xmax, ymax)."""
    x0, y0, x1, y1 = rect_m
    if fp.kind == "circle":
        cx, cy = fp.center_xy_m
        r = fp.radius_m + margin_m
        return cx - r >= x0 and cx + r <= x1 and cy - r >= y0 and cy + r <= y1
    c = fp.corners_m()
    return bool(
        c[:, 0].min() - margin_m >= x0
        and c[:, 0].max() + margin_m <= x1
        and c[:, 1].min() - margin_m >= y0
        and c[:, 1].max() + margin_m <= y1
    )
