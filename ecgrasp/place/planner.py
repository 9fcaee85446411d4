"""Interference selection, the moving sequence, placement search and the plan (BRIEF.md stage 5).

:func:`plan_placements` takes the objects table of a ``fit-ellipses`` artifact as data (a dict of
columns, interfaces item 4) and returns the ``ecgrasp.plan/1`` dict. Which objects are moved,
and in what order, is the *interference mode* (``docs/method.md``):

- ``gripper`` (default): the objects in the way of the gripper's fingers (:mod:`ecgrasp.place.
  gripper`) on their way down to a grasp of the target; the target's grasp and the sequence
  of moves (each move itself a clear grasp) with the fewest moves, then the least displacement,
  then the best clearance (:mod:`ecgrasp.place.sequence`); placements are kept out of the
  hand's way to every later pick and to the target;
- ``dt`` (the paper's rule): every object whose centre is within Dt of the target's, nearest
  first, each grasped across its width (``size_m[1]`` ≤ the gripper's maximum opening).

Each move: the placement method proposes a pose for the moved object g (``ellipse``: minimum
of the resultant elliptical-cone field over the valid centres of a grid, then refined
continuously); the shared checker (:mod:`ecgrasp.place.constraints`) validates it; g is moved
there and becomes a repulsive object for the next stage.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from ecgrasp.detect.labels import same_label
from ecgrasp.field.ellipse import Ellipse
from ecgrasp.field.potential import (
    FieldParams,
    Grid,
    ObjectField,
)
from ecgrasp.place.constraints import (
    PlacementConstraints,
    check_placement,
)
from ecgrasp.place.dt import DT_M
from ecgrasp.place.gripper import (
    Boxes,
    Grasp,
    GripperParams,
    grasp_at,
    grasp_yaws,
    grasps_of,
    in_the_way,
    sweep_gaps_m,
    sweeps_gaps_m,
    ways_from_gaps,
    wrap_half_pi,
)
from ecgrasp.place.methods import METHODS as _PROPOSERS
from ecgrasp.place.methods import ellipse_fields
from ecgrasp.place.methods import method as _method
from ecgrasp.place.search import Proposal, StageContext
from ecgrasp.place.sequence import search_sequences
from ecgrasp.place.workspace_polygon import as_polygon

METHODS = tuple(_PROPOSERS)  # ("ellipse", "rect-apf", "rsc", "circle"): methods.py
INTERFERENCE = ("gripper", "dt")
#: Shortest sequences whose placements are computed, to pick the least displacement among them.
_SEQUENCE_CANDIDATES = 3
PLACE_YAWS = ("keep", "free")
_FREE_YAW_STEPS = 12  # π/12 = 15° apart; an ellipse is symmetric under a turn by π


@dataclass(frozen=True)
class PlannerParams:
    """Every option of the planner (the plan's ``parameters``).

    Attributes
    ----------
    method : str
        'ellipse' (ours), 'rect-apf', 'rsc' or 'circle'.
    interference : str
        'gripper' (the objects in the fingers' way, the default) or 'dt' (the paper's rule).
    dt_m : float
        Dt (``interference = 'dt'``): interference threshold on the centre distance to the
        target, and the minimum distance of a placed centre from it. The gripper mode reports
        the objects left within Dt and does not use it otherwise.
    clearance_m : float
        Minimum gap between a placed footprint and every other footprint.
    resolution_m : float
        Grid step of the placement search (the answer is refined below it).
    place_yaw : str
        'keep' (the object keeps its yaw) or 'free' (the planner picks it, 15° steps).
    gripper : GripperParams
        The gripper (section ``[gripper]``); its ``max_opening_m`` is the plan's
        ``gripper_max_width_m``.
    field : FieldParams
        μ and the other field parameters.
    rsc_samples : int
        Number of placements the rsc baseline samples.
    """

    method: str = "ellipse"
    interference: str = "gripper"
    dt_m: float = DT_M
    clearance_m: float = 0.01
    resolution_m: float = 0.005
    place_yaw: str = "keep"
    gripper: GripperParams = field(default_factory=GripperParams)
    field: FieldParams = field(default_factory=FieldParams)
    rsc_samples: int = 2000

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ValueError(f"method must be one of {', '.join(METHODS)}, got {self.method!r}")
        if self.place_yaw not in PLACE_YAWS:
            raise ValueError(f"place_yaw must be 'keep' or 'free', got {self.place_yaw!r}")
        if self.interference not in INTERFERENCE:
            raise ValueError(f"interference must be 'gripper' or 'dt', got {self.interference!r}")
        for name in ("dt_m", "resolution_m"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be finite and > 0, got {v}")
        if not (np.isfinite(self.clearance_m) and self.clearance_m >= 0):
            raise ValueError(f"clearance_m must be finite and ≥ 0, got {self.clearance_m}")

    def to_dict(self) -> dict[str, Any]:
        return {
            "method": self.method,
            "interference": self.interference,
            "dt_m": self.dt_m,
            "clearance_m": self.clearance_m,
            "resolution_m": self.resolution_m,
            "place_yaw": self.place_yaw,
            "gripper_max_width_m": self.gripper.max_opening_m,
            "gripper": self.gripper.to_dict(),
            "mu": self.field.mu,
            "k_rep": self.field.k_rep,
            "kappa": self.field.kappa,
            "h_ref_m": self.field.h_ref_m,
            "rsc_samples": self.rsc_samples,
        }


@dataclass
class SceneState:
    """The objects of one frame, as the planner moves them.

    Arrays are indexed by row of the objects table; ``ellipses[i]`` is the footprint of row i at
    its current pose, ``centers_table_m[i]`` its 3-D box centre (table frame).
    """

    ids: np.ndarray
    labels: list[str]
    sources: list[str]
    scores: np.ndarray
    centers_table_m: np.ndarray
    yaws_rad: np.ndarray
    sizes_m: np.ndarray
    ellipses: list[Ellipse]
    round_: np.ndarray | None = None  # (N,) bool: round footprint (diameter at every yaw)

    @property
    def heights_m(self) -> np.ndarray:
        return self.sizes_m[:, 2]

    def xy(self) -> np.ndarray:
        return np.array([e.center_m for e in self.ellipses]).reshape(-1, 2)

    def is_round(self, row: int) -> bool:
        return bool(self.round_ is not None and self.round_[row])

    def boxes(self) -> Boxes:
        """The objects' 3-D boxes at their current poses, for the gripper's sweep."""
        return Boxes(
            self.centers_table_m[:, :2].copy(),
            self.yaws_rad.copy(),
            self.sizes_m[:, :2] / 2,
            self.sizes_m[:, 2].copy(),
        )

    def grasps(self, row: int, gripper: GripperParams) -> tuple[list[Grasp], float]:
        """Every grasp of ``row`` at its current pose, and its narrowest width."""
        return grasps_of(
            row,
            center_xy_m=self.centers_table_m[row, :2],
            yaw_rad=float(self.yaws_rad[row]),
            size_m=self.sizes_m[row],
            round_=self.is_round(row),
            gripper=gripper,
        )


@dataclass
class StageRecord:
    """One stage of the plan, for the field artifact: grasped row, fields, proposal, mask."""

    step: int
    grasped_id: int
    fields: list[ObjectField]
    proposal: Proposal | None
    constraints: PlacementConstraints
    semi_axes_m: tuple[float, float]
    yaw_rad: float
    other_ellipses: list[Ellipse]


@dataclass
class PlanResult:
    """What :func:`run_planner` returns: the plan dict and the per-stage records."""

    plan: dict[str, Any]
    stages: list[StageRecord]


# ---------------------------------------------------------------------------------------------
# input


_REQUIRED = (
    "id",
    "label",
    "source",
    "score",
    "center_table_m",
    "yaw_rad",
    "size_m",
    "ellipse_center_m",
    "ellipse_semi_axes_m",
    "ellipse_yaw_rad",
)


def scene_from_table(objects: Mapping[str, np.ndarray]) -> SceneState:
    """A :class:`SceneState` from the columns of an objects table (interfaces item 4).

    Raises ValueError naming a missing or malformed column.
    """
    missing = [c for c in _REQUIRED if c not in objects]
    if missing:
        raise ValueError(f"objects table lacks column(s) {', '.join(missing)}")
    n = len(objects["id"])
    shapes = {
        "center_table_m": (n, 3),
        "size_m": (n, 3),
        "ellipse_center_m": (n, 2),
        "ellipse_semi_axes_m": (n, 2),
    }
    for c in _REQUIRED:
        arr = np.asarray(objects[c])
        want = shapes.get(c, (n,))
        if arr.shape != want and not (n == 0 and arr.size == 0):
            raise ValueError(f"objects column {c} has shape {arr.shape}, expected {want}")
    ids = np.asarray(objects["id"], dtype=np.int64).reshape(n)
    round_ = None
    if "round" in objects:
        round_ = np.asarray(objects["round"], dtype=bool).reshape(n)
    if len(set(ids.tolist())) != n:
        raise ValueError("objects table has duplicate ids")
    centers = np.asarray(objects["center_table_m"], dtype=np.float64).reshape(n, 3)
    semi = np.asarray(objects["ellipse_semi_axes_m"], dtype=np.float64).reshape(n, 2)
    ec = np.asarray(objects["ellipse_center_m"], dtype=np.float64).reshape(n, 2)
    eyaw = np.asarray(objects["ellipse_yaw_rad"], dtype=np.float64).reshape(n)
    ellipses = []
    for i in range(n):
        a, b = semi[i]
        if not (np.isfinite(a) and np.isfinite(b) and a > 0 and b > 0):
            raise ValueError(f"object {ids[i]} has invalid ellipse semi-axes ({a}, {b})")
        if b > a:
            a, b, ey = b, a, eyaw[i] + np.pi / 2
        else:
            ey = eyaw[i]
        ellipses.append(Ellipse((float(ec[i, 0]), float(ec[i, 1])), (float(a), float(b)), ey))
    return SceneState(
        ids=ids,
        labels=[str(s) for s in np.asarray(objects["label"]).reshape(n)],
        sources=[str(s) for s in np.asarray(objects["source"]).reshape(n)],
        scores=np.asarray(objects["score"], dtype=np.float64).reshape(n),
        centers_table_m=centers.copy(),
        yaws_rad=np.asarray(objects["yaw_rad"], dtype=np.float64).reshape(n).copy(),
        sizes_m=np.asarray(objects["size_m"], dtype=np.float64).reshape(n, 3),
        ellipses=ellipses,
        round_=round_,
    )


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


# ---------------------------------------------------------------------------------------------
# the plan


def _to_base(T: np.ndarray | None, p: np.ndarray) -> list[float] | None:
    if T is None:
        return None
    return [float(v) for v in (T[:3, :3] @ p + T[:3, 3])]


def run_planner(
    objects: Mapping[str, np.ndarray],
    *,
    target: str | int,
    workspace_table_m: Sequence[float],
    workspace_polygon_table_m: np.ndarray | Sequence[Sequence[float]] | None = None,
    params: PlannerParams = PlannerParams(),
    labels_image: np.ndarray | None = None,
    T_base_from_table: np.ndarray | None = None,
    T_table_from_camera: np.ndarray | None = None,
    source: Mapping[str, Any] | None = None,
    rng: int | np.random.Generator | None = None,
) -> PlanResult:
    """Plan the moves that free the target; see :func:`plan_placements` (this also returns the
    per-stage fields, for the field artifact)."""
    from ecgrasp.place.plan import build_plan

    t_start = time.perf_counter()
    rng = np.random.default_rng(rng)
    ws = tuple(float(v) for v in workspace_table_m)
    if len(ws) != 4 or not (ws[2] > ws[0] and ws[3] > ws[1]) or not all(np.isfinite(ws)):
        raise ValueError(
            f"workspace must be xmin,ymin,xmax,ymax with max > min, got {workspace_table_m}"
        )
    poly = None
    if workspace_polygon_table_m is not None:
        poly = as_polygon(workspace_polygon_table_m, name="workspace polygon")
    ws_record = {
        "workspace_table_m": list(ws),
        "workspace_polygon_table_m": None if poly is None else poly.tolist(),
    }
    scene = scene_from_table(objects)
    T_bt = None if T_base_from_table is None else np.asarray(T_base_from_table, dtype=np.float64)
    initial = replace(
        scene,
        centers_table_m=scene.centers_table_m.copy(),
        yaws_rad=scene.yaws_rad.copy(),
        ellipses=list(scene.ellipses),
    )
    match = find_target(scene, target, labels_image=labels_image)
    t_row, reason = match.row, match.reason
    timings: dict[str, float] = {}
    common = dict(
        params=params,
        source=source,
        T_base_from_table=T_bt,
        T_table_from_camera=T_table_from_camera,
        initial=initial,
    )
    if t_row is None:
        timings["total"] = (time.perf_counter() - t_start) * 1e3
        plan = build_plan(
            status="target_not_found",
            reason=reason,
            target_row=None,
            moves=[],
            scene=scene,
            timings_ms=timings,
            **common,
        )
        plan["parameters"].update(ws_record, target=str(target))
        return PlanResult(plan, [])
    snap_record = None if match.snap is None else match.snap.to_dict()

    grid = Grid.over(ws, params.resolution_m)
    base = _Run(scene, t_row, ws, poly, params, grid, rng, T_bt)
    out = _plan_dt(base) if params.interference == "dt" else _plan_gripper(base)
    timings.update(out.run.timings)
    timings["total"] = (time.perf_counter() - t_start) * 1e3
    plan = build_plan(
        status=out.status,
        reason=out.reason,
        target_row=t_row,
        moves=out.run.moves,
        scene=out.run.scene,
        timings_ms=timings,
        **common,
    )
    plan["parameters"].update(ws_record, target=str(target))
    moved_ids = {m["object_id"] for m in out.run.moves}
    for o in plan["objects"]:
        d = o["distance_to_target_m"]
        o["within_dt"] = bool(o["id"] != plan["target_id"] and d is not None and d < params.dt_m)
        if params.interference == "gripper":
            o["interference"] = o["id"] in moved_ids
    if out.target_grasp is not None:
        plan["grasp"]["gripper"] = out.target_grasp.to_dict()
    plan["interference"] = _interference_record(out, params, initial, t_row, moved_ids)
    if snap_record is not None:
        plan["target_snap"] = snap_record
    return PlanResult(plan, out.run.stages)


def _interference_record(
    out: _Outcome,
    params: PlannerParams,
    initial: SceneState,
    t_row: int,
    moved_ids: set[int],
) -> dict[str, Any]:
    """The plan's ``interference`` record: the mode, the objects left within Dt, the search."""
    xy = initial.xy()
    dist = np.hypot(*(xy - xy[t_row]).T)
    left = []
    for i in np.argsort(dist, kind="stable"):
        oid = int(initial.ids[i])
        if i == t_row or dist[i] >= params.dt_m or oid in moved_ids:
            continue
        left.append(
            {
                "object_id": oid,
                "distance_to_target_m": float(dist[i]),
                "why": out.left_reasons.get(int(i), "not moved: the plan stopped before it"),
            }
        )
    rec: dict[str, Any] = {"mode": params.interference, "dt_m": params.dt_m, "left_within_dt": left}
    rec.update(out.search)
    return rec


@dataclass
class _Run:
    """One attempt at the moves: a copy of the scene and the moves, stages and timings made on
    it (the gripper mode tries several sequences and keeps the best)."""

    scene: SceneState
    t_row: int
    ws: tuple[float, float, float, float]
    poly: np.ndarray | None
    params: PlannerParams
    grid: Grid
    rng: np.random.Generator
    T_bt: np.ndarray | None
    moves: list[dict[str, Any]] = field(default_factory=list)
    stages: list[StageRecord] = field(default_factory=list)
    timings: dict[str, float] = field(default_factory=dict)

    def fork(self) -> _Run:
        return _Run(
            _copy_scene(self.scene), self.t_row, self.ws, self.poly, self.params, self.grid,
            self.rng, self.T_bt, list(self.moves), list(self.stages), dict(self.timings),
        )  # fmt: skip

    def move(
        self,
        g: int,
        *,
        dt_m: float,
        grasp: Grasp,
        in_the_way: dict[str, Any],
        keep_out: Sequence[Ellipse] = (),
        keep_out_names: Sequence[str] = (),
    ) -> str | None:
        """Place object row ``g`` (the method's proposal, checked); None when done, else why
        not. The move is recorded with its pick grasp and why it was in the way."""
        scene, params = self.scene, self.params
        step = len(self.moves) + 1
        xy = scene.xy()
        t = self.t_row
        label = _name(scene, g)
        others = [i for i in range(len(scene.ids)) if i != g]
        d_cg = float(np.min(np.hypot(*(xy[others] - xy[g]).T))) if others else 1.0
        constraints = PlacementConstraints(
            self.ws,
            (float(xy[t, 0]), float(xy[t, 1])),
            dt_m,
            params.clearance_m,
            self.poly,
            keep_out=tuple(keep_out),
            keep_out_names=tuple(keep_out_names),
        )
        e_g = scene.ellipses[g]
        if params.place_yaw == "free":
            yaws = [e_g.yaw_rad + k * np.pi / _FREE_YAW_STEPS for k in range(_FREE_YAW_STEPS)]
        else:
            yaws = [e_g.yaw_rad]
        ctx = StageContext(
            g, others, t, scene, d_cg, constraints, params, yaws, self.grid, self.rng
        )
        t0 = time.perf_counter()
        prop = _method(params.method)(ctx)
        self.timings[f"stage_{step}"] = (time.perf_counter() - t0) * 1e3
        other_ell = [scene.ellipses[i] for i in others]
        self.stages.append(
            StageRecord(
                step,
                int(scene.ids[g]),
                prop.fields if prop and prop.fields else ellipse_fields(ctx),
                prop,
                constraints,
                e_g.semi_axes_m,
                prop.yaw_rad if prop else e_g.yaw_rad,
                other_ell,
            )
        )
        if prop is None:
            why = []
            if dt_m > 0:
                why.append(f"is closer than Dt = {dt_m:.3f} m to the target")
            why.append("lets its footprint leave the workspace")
            if keep_out:
                why.append("comes within the gripper's way to an object still to be grasped")
            why.append(f"comes within {params.clearance_m:.3f} m of another object")
            return (
                f"no valid placement for {label}: every centre in the workspace "
                + ", ".join(why[:-1])
                + f" or {why[-1]}"
            )
        moved_e = e_g.moved(prop.center_m, prop.yaw_rad)
        check = check_placement(moved_e, other_ell, constraints)
        if not check.ok:
            return (
                f"method {params.method} proposed an invalid placement for {label}: {check.reason}"
            )
        dyaw = prop.yaw_rad - e_g.yaw_rad
        pick_c = scene.centers_table_m[g].copy()
        place_c = np.array([prop.center_m[0], prop.center_m[1], pick_c[2]])
        # The box centre moves rigidly with the ellipse centre (they may differ slightly).
        off = pick_c[:2] - e_g.center
        c, s = np.cos(dyaw), np.sin(dyaw)
        place_c[:2] = np.array(prop.center_m) + np.array(
            [c * off[0] - s * off[1], s * off[0] + c * off[1]]
        )
        new_yaw = wrap_half_pi(scene.yaws_rad[g] + dyaw)
        self.moves.append(
            {
                "step": step,
                "object_id": int(scene.ids[g]),
                "pick": {
                    "center_table_m": [float(v) for v in pick_c],
                    "center_base_m": _to_base(self.T_bt, pick_c),
                    "yaw_rad": float(scene.yaws_rad[g]),
                    "grasp_width_m": float(scene.sizes_m[g, 1]),
                    "grasp": grasp.to_dict(),
                },
                "place": {
                    "center_table_m": [float(v) for v in place_c],
                    "center_base_m": _to_base(self.T_bt, place_c),
                    "yaw_rad": float(new_yaw),
                    "grasp": grasp.moved((place_c[0], place_c[1]), dyaw).to_dict(),
                },
                "field_value": float(prop.field_value),
                "clearance_m": float(check.clearance_m),
                "in_the_way": in_the_way,
            }
        )
        scene.ellipses[g] = moved_e
        scene.centers_table_m[g] = place_c
        scene.yaws_rad[g] = new_yaw
        return None


@dataclass
class _Outcome:
    """An interference mode's result: status, reason, the run kept, the target's grasp, the
    reasons objects within Dt stayed, and the search record."""

    status: str
    reason: str | None
    run: _Run
    target_grasp: Grasp | None
    left_reasons: dict[int, str] = field(default_factory=dict)
    search: dict[str, Any] = field(default_factory=dict)


def _copy_scene(scene: SceneState) -> SceneState:
    return replace(
        scene,
        centers_table_m=scene.centers_table_m.copy(),
        yaws_rad=scene.yaws_rad.copy(),
        ellipses=list(scene.ellipses),
    )


def _name(scene: SceneState, row: int) -> str:
    return f"object {int(scene.ids[row])} ({scene.labels[row]})"


def _plan_dt(run: _Run) -> _Outcome:
    """The paper's rule: move every object within Dt of the target, nearest first."""
    scene, params, t_row = run.scene, run.params, run.t_row
    gp = params.gripper
    dt = params.dt_m
    moved_rows: set[int] = set()
    for _ in range(len(scene.ids)):
        xy = scene.xy()
        dist = np.hypot(*(xy - xy[t_row]).T)
        interf = [i for i in np.argsort(dist, kind="stable") if i != t_row and dist[i] < dt]
        if not interf:
            break
        g = int(interf[0])
        label = _name(scene, g)
        if g in moved_rows:
            reason = f"{label} is again within Dt of the target after its move"
            return _Outcome("infeasible", reason, run, None)
        width = float(scene.sizes_m[g, 1])
        if width > gp.max_opening_m:
            reason = (
                f"{label} is {width:.3f} m wide, more than the gripper's "
                f"{gp.max_opening_m:.3f} m: it cannot be grasped to clear the target"
            )
            return _Outcome("infeasible", reason, run, None)
        why = {
            "rule": "dt",
            "distance_to_target_m": float(dist[g]),
            "reason": f"its centre is {dist[g]:.3f} m from the target's, within Dt = {dt:.3f} m",
        }
        reason = run.move(g, dt_m=dt, grasp=across_width(scene, g, gp), in_the_way=why)
        if reason is not None:
            return _Outcome("infeasible", reason, run, None)
        moved_rows.add(g)
    width = float(scene.sizes_m[t_row, 1])
    if width > gp.max_opening_m:
        reason = (
            f"the target, {_name(scene, t_row)}, is {width:.3f} m wide, more than the "
            f"gripper's {gp.max_opening_m:.3f} m"
        )
        return _Outcome("infeasible", reason, run, None)
    status = "ok" if run.moves else "no_interference"
    return _Outcome(status, None, run, across_width(scene, t_row, gp))


def across_width(scene: SceneState, row: int, gripper: GripperParams) -> Grasp:
    """The paper's grasp of ``row``: the jaws across its footprint's width (``size_m[1]``),
    opened by the margins where the gripper allows."""
    return grasp_at(
        row,
        center_xy_m=scene.centers_table_m[row, :2],
        yaw_rad=wrap_half_pi(float(scene.yaws_rad[row]) + np.pi / 2),
        width_m=float(scene.sizes_m[row, 1]),
        height_m=float(scene.sizes_m[row, 2]),
        gripper=gripper,
    )


def _hand_keep_out(grasp: Grasp, height_m: float) -> list[Ellipse]:
    """Where an object ``height_m`` tall may not be set down, for the hand's way to ``grasp``:
    the circumscribed ellipse (semi-axes √2 × the half-sizes, the smallest through the corners
    with the rectangle's axes) of each prism whose bottom is below that height (an object lower
    than the fingertips is in nobody's way; one lower than the palm only in the fingers')."""
    centres, halves, bottoms = grasp.prisms()
    return [
        Ellipse(
            (float(c[0]), float(c[1])), (np.sqrt(2.0) * h[0], np.sqrt(2.0) * h[1]), grasp.yaw_rad
        )
        for c, h, z in zip(centres, halves, bottoms, strict=True)
        if height_m > z
    ]


def _plan_gripper(run: _Run) -> _Outcome:
    """Move only what is in the gripper's way: the shortest sequence of clear picks that frees
    a grasp of the target (fewest moves, then least displacement, then best clearance)."""
    scene, params, t_row = run.scene, run.params, run.t_row
    gp, clr = params.gripper, params.clearance_m
    n = len(scene.ids)
    t0 = time.perf_counter()
    boxes = scene.boxes()
    grasps: dict[int, list[Grasp]] = {}
    narrowest: dict[int, float] = {}
    ways: dict[int, list[list[tuple[int, str]]]] = {}
    room: dict[int, np.ndarray] = {}  # (G, N) sweep gaps of each grasp to each box, as it stands
    # the grasps and sweeps of the target, then of what is in their way, and so on: only the
    # objects that can matter (most of a table never does)
    todo = [t_row]
    while todo:
        r = todo.pop()
        if r in ways:
            continue
        grasps[r], narrowest[r] = scene.grasps(r, gp)
        room[r], which = sweeps_gaps_m(grasps[r], boxes)
        ways[r] = ways_from_gaps(room[r], which, clearance_m=clr)
        todo.extend(b for w in ways[r] for b, _ in w if b not in ways)
    blockers = {r: [frozenset(b for b, _ in w) for w in ways[r]] for r in ways}
    xy = scene.xy()
    dist = np.hypot(*(xy - xy[t_row]).T)
    prio = {r: float(dist[r]) for r in range(n)}
    search_rec: dict[str, Any] = {
        "target_grasps_tried": len(grasp_yaws(0.0, gp.yaw_step_deg)),
        "target_grasps_fit": len(grasps[t_row]),
    }
    if not grasps[t_row]:
        run.timings["sequence"] = (time.perf_counter() - t0) * 1e3
        reason = (
            f"the target, {_name(scene, t_row)}, is {narrowest[t_row]:.3f} m across at its "
            f"narrowest, more than the gripper's {gp.max_opening_m:.3f} m opening less "
            f"2 x {gp.opening_margin_m:.4f} m margin"
        )
        return _Outcome("infeasible", reason, run, None, search=search_rec)
    res = search_sequences(
        blockers[t_row], {r: blockers[r] for r in blockers if r != t_row}, priority=prio
    )
    run.timings["sequence"] = (time.perf_counter() - t0) * 1e3
    search_rec.update(
        search="exact" if res.exact else "beam",
        relevant_ids=[int(scene.ids[r]) for r in res.relevant],
        states=res.states,
    )
    within = [r for r in range(n) if r != t_row and dist[r] < params.dt_m]
    if not res.candidates:
        reason = _no_sequence_reason(scene, t_row, grasps, ways, narrowest, gp)
        return _Outcome("infeasible", reason, run, None, search=search_rec)
    first = res.candidates[0]
    if not first.order:
        kt = max(first.target_grasps, key=lambda k: float(room[t_row][k].min()))
        left = {r: "not in the gripper's way" for r in within}
        search_rec["sequences_tried"] = 0
        return _Outcome("no_interference", None, run, grasps[t_row][kt], left, search_rec)
    best: tuple[tuple[float, float], _Run, Grasp] | None = None
    first_reason = None
    tried = 0
    for cand in res.candidates[:_SEQUENCE_CANDIDATES]:
        tried += 1
        attempt = run.fork()
        got = _try_sequence(attempt, cand.order, cand.target_grasps, grasps, blockers, ways, room)
        if isinstance(got, str):
            first_reason = first_reason or got
            continue
        tg, displacement = got
        final_gap = float(sweep_gaps_m(tg, attempt.scene.boxes())[0].min())
        key = (round(displacement, 9), -final_gap)
        if best is None or key < best[0]:
            best = (key, attempt, tg)
    search_rec["sequences_tried"] = tried
    run.timings["sequence"] = (time.perf_counter() - t0) * 1e3
    if best is None:
        return _Outcome("infeasible", first_reason, run, None, search=search_rec)
    _, kept, tg = best
    moved = {m["object_id"] for m in kept.moves}
    left = {r: "not in the gripper's way" for r in within if int(scene.ids[r]) not in moved}
    return _Outcome("ok", None, kept, tg, left, search_rec)


def _try_sequence(
    run: _Run,
    order: tuple[int, ...],
    target_options: tuple[int, ...],
    grasps: Mapping[int, list[Grasp]],
    blockers: Mapping[int, list[frozenset[int]]],
    ways: Mapping[int, list[list[tuple[int, str]]]],
    room: Mapping[int, np.ndarray],
) -> tuple[Grasp, float] | str:
    """Carry out one sequence on ``run``: (the target's grasp, total displacement in metres),
    or the reason it fails. ``room[r]`` is the (G, N) sweep gaps of row r's grasps in the
    initial scene (the scene of ``run``)."""
    scene, params, t_row = run.scene, run.params, run.t_row
    clr = params.clearance_m
    n = len(scene.ids)
    moved_set = set(order)
    stay = [r for r in range(n) if r not in moved_set]

    def most_room(r: int, options: Sequence[int], rows: list[int]) -> int:
        # the grasp among ``options`` with the largest gap to the boxes of ``rows``
        return max(options, key=lambda j: float(room[r][j, rows].min()) if rows else np.inf)

    # the target's grasp: among those this sequence frees, the one with the most room
    kt = most_room(t_row, target_options, stay)
    tg = grasps[t_row][kt]
    # each pick's grasp: among those clear once the earlier moves are made, the most room
    picks: dict[int, int] = {}
    for i, r in enumerate(order):
        done = set(order[:i])
        ok = [j for j, need in enumerate(blockers[r]) if need <= done]
        rest = [q for q in range(n) if q not in done]
        picks[r] = most_room(r, ok, rest)
    # why each was in the way: of the target's grasp, else of the first later pick it blocks
    why: dict[int, dict[str, Any]] = {}
    for i, r in enumerate(order):
        hit = dict(ways[t_row][kt]).get(r)
        if hit is not None:
            why[r] = {
                "rule": "gripper",
                "of_object_id": int(scene.ids[t_row]),
                "prism": hit,
                "reason": f"its box meets the gripper's {hit} on the way down to the target",
            }
            continue
        for s in order[i + 1 :]:
            hit = dict(ways[s][picks[s]]).get(r)
            if hit is not None:
                why[r] = {
                    "rule": "gripper",
                    "of_object_id": int(scene.ids[s]),
                    "prism": hit,
                    "reason": f"its box meets the gripper's {hit} on the way down to "
                    f"{_name(scene, s)}, which is in the way",
                }
                break
    displacement = 0.0
    for i, r in enumerate(order):
        g = grasps[r][picks[r]]
        blocked = in_the_way(g, scene.boxes(), clearance_m=clr)
        if blocked:
            return (
                f"{_name(scene, blocked[0][0])} is in the gripper's way to {_name(scene, r)} "
                "after the earlier moves"
            )
        h = float(scene.sizes_m[r, 2])
        keep: list[Ellipse] = []
        names: list[str] = []
        for q, whose in [
            (tg, "the target"),
            *((grasps[s][picks[s]], _name(scene, s)) for s in order[i + 1 :]),
        ]:
            ells = _hand_keep_out(q, h)
            keep += ells
            names += [f"the gripper's way to {whose}"] * len(ells)
        before = scene.centers_table_m[r, :2].copy()
        reason = run.move(
            r,
            dt_m=0.0,
            grasp=g,
            in_the_way=why.get(r, {"rule": "gripper", "reason": "in the way"}),
            keep_out=keep,
            keep_out_names=names,
        )
        if reason is not None:
            return reason
        displacement += float(np.hypot(*(scene.centers_table_m[r, :2] - before)))
    blocked = in_the_way(tg, scene.boxes(), clearance_m=clr)
    if blocked:
        return (
            f"{_name(scene, blocked[0][0])} is in the gripper's way to the target after the moves"
        )
    return tg, displacement


def _no_sequence_reason(
    scene: SceneState,
    t_row: int,
    grasps: Mapping[int, list[Grasp]],
    ways: Mapping[int, list[list[tuple[int, str]]]],
    narrowest: Mapping[int, float],
    gp: GripperParams,
) -> str:
    """Why no sequence frees the target: the object that cannot be grasped and stands in the
    way of the most target grasps, else the pick that stays blocked."""
    k_all = len(grasps[t_row])
    counts: dict[int, int] = {}
    for w in ways[t_row]:
        for r in {b for b, _ in w}:
            if not grasps[r]:
                counts[r] = counts.get(r, 0) + 1
    if counts:
        r = max(counts, key=lambda q: (counts[q], -q))
        return (
            f"{_name(scene, r)} is in the gripper's way to the target at {counts[r]} of its "
            f"{k_all} grasps and cannot itself be grasped: it is {narrowest[r]:.3f} m across at "
            f"its narrowest, more than the gripper's {gp.max_opening_m:.3f} m opening less the "
            "margins"
        )
    # a blocker of the target's least blocked grasp that no grasp of its own leaves clear of
    # what must stay (the target, objects that cannot be grasped)
    movable = {r for r in grasps if r != t_row and grasps[r]}
    least = min(ways[t_row], key=len)
    for b, _ in least:
        stuck = [
            next(q for q, _ in w if q not in movable or q == b) for w in ways[b] if
            any(q not in movable for q, _ in w)
        ]  # fmt: skip
        if len(stuck) == len(ways[b]):
            culprits = sorted(set(stuck), key=stuck.count, reverse=True)
            what = " or ".join(
                "the target" if q == t_row else _name(scene, q) for q in culprits[:2]
            )
            return (
                f"{_name(scene, b)} is in the gripper's way to the target and cannot be picked "
                f"clear: at each of its {len(ways[b])} grasps the gripper would meet {what}"
            )
    return (
        f"no order of moves frees any of the target's {k_all} grasps: the objects in their way "
        "are hemmed in by objects that cannot be grasped or by each other"
    )


def plan_placements(
    objects: Mapping[str, np.ndarray],
    *,
    target: str | int,
    workspace_table_m: Sequence[float],
    workspace_polygon_table_m: np.ndarray | Sequence[Sequence[float]] | None = None,
    params: PlannerParams = PlannerParams(),
    labels_image: np.ndarray | None = None,
    T_base_from_table: np.ndarray | None = None,
    T_table_from_camera: np.ndarray | None = None,
    source: Mapping[str, Any] | None = None,
    rng: int | np.random.Generator | None = None,
) -> dict[str, Any]:
    """Plan how to clear the interference objects and grasp the target: the ``ecgrasp.plan/1`` dict.

    Parameters
    ----------
    objects : mapping of str to ndarray
        The objects table of one frame of a ``fit-ellipses`` artifact (interfaces item 4):
        ``id``, ``label``, ``source``, ``score``, ``center_table_m`` (N, 3), ``center_base_m``
        (optional), ``yaw_rad``, ``size_m`` (N, 3), ``ellipse_center_m`` (N, 2),
        ``ellipse_semi_axes_m`` (N, 2), ``ellipse_yaw_rad``; table frame, metres, radians.
    target : str or int
        A class label, ``id:N`` or ``pixel:U,V`` (needs ``labels_image``).
    workspace_table_m : sequence of 4 floats
        (xmin, ymin, xmax, ymax) of the workspace Wm, table frame.
    workspace_polygon_table_m : (K, 2) array-like, optional
        Wm as a simple polygon (table frame, metres; the default workspace of a log: the board
        shrunk by its clearance): every placed footprint lies inside it and inside the
        rectangle (which should hold it; the field grid covers the rectangle). None: the
        rectangle alone. Both are recorded in the plan's ``parameters``.
    params : PlannerParams
    labels_image : ndarray of int32, shape (H, W), optional
        The instance label image (value = object id), for ``pixel:U,V``.
    T_base_from_table, T_table_from_camera : ndarray (4, 4), optional
        Reported in the plan; the first also gives every ``center_base_m``.
    source : mapping, optional
        ``{"log", "frame_index", "log_time_ns"}`` for the plan's ``source``.
    rng : int or Generator, optional
        Seed of the rsc baseline's sampling (the other methods are deterministic).

    Returns
    -------
    dict
        The plan; ``status`` is ok, no_interference, infeasible or target_not_found (then
        ``reason`` says why). Raises ValueError for malformed input.
    """
    return run_planner(
        objects,
        target=target,
        workspace_table_m=workspace_table_m,
        workspace_polygon_table_m=workspace_polygon_table_m,
        params=params,
        labels_image=labels_image,
        T_base_from_table=T_base_from_table,
        T_table_from_camera=T_table_from_camera,
        source=source,
        rng=rng,
    ).plan
