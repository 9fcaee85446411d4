"""Which object is the target: a class label, ``id:N`` or ``pixel:U,V`` (a pixel on no object
snaps to the nearest object pixel within :data:`PIXEL_SNAP_RADIUS_PX`)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ecgrasp.detect.labels import same_label
from ecgrasp.place.scene import SceneState

#: How far (pixels, Euclidean) a ``pixel:U,V`` target on no object looks for one: a click 2 px
#: beside a mug's thin handle, or on the 1-3 px of mixed pixels that the segmentation leaves out
#: at every silhouette, still picks that object. 8 px is 1.3-2.2 cm at 1 m (focal lengths of
#: 615 px, a VGA RealSense, to 365 px, a Kinect v2 depth image): a near miss, not a pick of the
#: table; where two objects lie within it, the nearer pixel wins.
PIXEL_SNAP_RADIUS_PX = 8.0


class PixelOutsideImageError(ValueError):
    """A ``pixel:U,V`` target outside the label image (a usage error: the CLI exits 2)."""


@dataclass(frozen=True)
class TargetSnap:
    """A ``pixel:U,V`` target on no object, moved to the nearest object pixel.

    Attributes
    ----------
    pixel_px : (int, int)
        The pixel given (u, v), rounded.
    snapped_px : (int, int)
        The object pixel taken instead.
    distance_px : float
        Between the two, pixels.
    radius_px : float
        The snap radius searched (:data:`PIXEL_SNAP_RADIUS_PX`).
    object_id : int
        The object under ``snapped_px``.
    """

    pixel_px: tuple[int, int]
    snapped_px: tuple[int, int]
    distance_px: float
    radius_px: float
    object_id: int

    def to_dict(self) -> dict[str, Any]:
        """The plan's ``target_snap`` record (docs/artifacts.md)."""
        return {
            "pixel_px": list(self.pixel_px),
            "snapped_px": list(self.snapped_px),
            "distance_px": round(self.distance_px, 3),
            "radius_px": self.radius_px,
            "object_id": self.object_id,
            "warning": self.warning(),
        }

    def warning(self) -> str:
        """One line for stderr and the plan's warnings."""
        (u, v), (su, sv) = self.pixel_px, self.snapped_px
        return (
            f"target pixel ({u}, {v}) is on no object; took object {self.object_id}, whose "
            f"nearest pixel ({su}, {sv}) is {self.distance_px:.1f} px away (snap radius "
            f"{self.radius_px:g} px)"
        )


def parse_pixel_target(spec: str) -> tuple[int, int] | None:
    """(u, v) of a ``pixel:U,V`` target, rounded to the nearest pixel; None for another kind
    of target. Raises ValueError when U,V is not two numbers."""
    spec = str(spec).strip()
    if not spec.startswith("pixel:"):
        return None
    try:
        u, v = (round(float(t)) for t in spec[6:].split(","))
    except (ValueError, OverflowError):
        raise ValueError(f"target {spec!r}: expected pixel:U,V with two numbers") from None
    return u, v


def check_pixel_target(spec: str | int, width: int, height: int) -> None:
    """Raise :class:`PixelOutsideImageError` when ``spec`` is a ``pixel:U,V`` outside a
    ``width`` x ``height`` image (the label image: the depth image's size); nothing for other
    targets. Callers check as soon as the image size is known, before any planning work."""
    if isinstance(spec, (int, np.integer)):
        return
    uv = parse_pixel_target(spec)
    if uv is None:
        return
    u, v = uv
    if not (0 <= u < width and 0 <= v < height):
        raise PixelOutsideImageError(
            f"target pixel ({u}, {v}) is outside the {width}x{height} label image "
            f"(u in 0..{width - 1}, v in 0..{height - 1})"
        )


def snap_pixel(
    labels_image: np.ndarray,
    u: int,
    v: int,
    ids: Sequence[int],
    *,
    radius_px: float = PIXEL_SNAP_RADIUS_PX,
) -> TargetSnap | None:
    """The nearest pixel within ``radius_px`` of (u, v) whose label is one of ``ids``, or None.

    Parameters
    ----------
    labels_image : ndarray, (H, W) int
        Instance labels (value = object id, 0 = table or background).
    u, v : int
        Column and row inside the image.
    ids : sequence of int
        The objects that may be taken.

    Ties (pixels at the same distance) go to the first in row-major order.
    """
    r = int(np.floor(radius_px))
    h, w = labels_image.shape[:2]
    v0, v1, u0, u1 = max(v - r, 0), min(v + r + 1, h), max(u - r, 0), min(u + r + 1, w)
    win = np.asarray(labels_image[v0:v1, u0:u1])
    vv, uu = np.mgrid[v0:v1, u0:u1]
    d2 = (uu - u) ** 2 + (vv - v) ** 2
    ok = np.isin(win, np.asarray(list(ids), dtype=np.int64)) & (d2 <= radius_px * radius_px)
    if not ok.any():
        return None
    k = int(np.argmin(np.where(ok, d2, np.iinfo(np.int64).max)))
    su, sv = int(uu.flat[k]), int(vv.flat[k])
    return TargetSnap(
        (u, v), (su, sv), float(np.sqrt(d2.flat[k])), float(radius_px), int(win.flat[k])
    )


@dataclass(frozen=True)
class TargetMatch:
    """What a target specification picks: the object's row (None: not found, ``reason`` says
    why) and, for a ``pixel:U,V`` on no object, the snap that found it."""

    row: int | None
    reason: str | None
    snap: TargetSnap | None = None


def find_target(
    scene: SceneState,
    target: str | int,
    *,
    labels_image: np.ndarray | None = None,
    snap_radius_px: float = PIXEL_SNAP_RADIUS_PX,
) -> TargetMatch:
    """The object a target specification picks (see :func:`resolve_target`).

    A ``pixel:U,V`` on no object (table, background, the mixed pixels at an object's rim, or a
    label the fit dropped) picks the object with the nearest pixel within ``snap_radius_px``
    (:func:`snap_pixel`), and says so in ``snap``; with none that near, ``target_not_found``.
    """
    ids = scene.ids.tolist()
    spec = f"id:{int(target)}" if isinstance(target, (int, np.integer)) else str(target).strip()
    if not spec:
        raise ValueError("target is empty; give a class label, id:N or pixel:U,V")
    if spec.startswith("id:"):
        try:
            oid = int(spec[3:])
        except ValueError:
            raise ValueError(f"target {spec!r}: expected id:N with an integer N") from None
        if oid in ids:
            return TargetMatch(ids.index(oid), None)
        return TargetMatch(
            None, f"no object has id {oid} (ids: {', '.join(map(str, ids)) or 'none'})"
        )
    uv = parse_pixel_target(spec)
    if uv is not None:
        if labels_image is None:
            raise ValueError("target pixel:U,V needs the objects artifact's 'labels' image")
        h, w = labels_image.shape[:2]
        check_pixel_target(spec, w, h)
        u, v = uv
        oid = int(labels_image[v, u])
        if oid in ids:
            return TargetMatch(ids.index(oid), None)
        snap = snap_pixel(labels_image, u, v, ids, radius_px=snap_radius_px)
        if snap is not None:
            return TargetMatch(ids.index(snap.object_id), None, snap)
        near = f"; no object pixel within {snap_radius_px:g} px"
        if oid == 0:
            why = f"pixel ({u}, {v}) is on no object (table or background)"
        else:
            why = f"pixel ({u}, {v}) has label {oid}, which no object has"
        return TargetMatch(None, why + near)
    rows = [i for i, lab in enumerate(scene.labels) if same_label(lab, spec)]
    if not rows:
        known = ", ".join(sorted(set(scene.labels))) or "none"
        return TargetMatch(None, f"no object is labelled {spec!r} (labels: {known})")
    scores = np.array([scene.scores[i] for i in rows])
    scores = np.where(np.isfinite(scores), scores, -np.inf)
    return TargetMatch(rows[int(np.argmax(scores))], None)


def resolve_target(
    scene: SceneState, target: str | int, *, labels_image: np.ndarray | None = None
) -> tuple[int | None, str | None]:
    """The row of the target object, or (None, reason).

    ``target`` is a class label (the highest-scoring object with it, matched case-insensitively:
    ``Cup`` picks a ``cup``), ``id:N`` (or an int N), or ``pixel:U,V`` (the object whose id is
    ``labels_image[V, U]``; a pixel on no object takes the object with the nearest pixel within
    :data:`PIXEL_SNAP_RADIUS_PX`, see :func:`find_target`, which also says whether it snapped).
    Raises ValueError for a malformed specification, :class:`PixelOutsideImageError` (a
    ValueError) for a pixel outside the label image.
    """
    m = find_target(scene, target, labels_image=labels_image)
    return m.row, m.reason
