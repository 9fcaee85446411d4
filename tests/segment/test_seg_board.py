"""The support surface ("board") and the rule that an object stands on it, on rendered scenes:
a gripper hanging over an object, an object beyond the board's edge (a board raised on a floor;
a table whose readings end), the default workspace inside the board."""

import functools

import numpy as np
from synth_scene import (
    KINECT_SD,
    Thing,
    camera_pose,
    render_depth,
)

from ecgrasp.place.workspace_polygon import boundary_rho, points_inside
from ecgrasp.segment.board import erode_polygon, largest_rectangle, support_surface, workspace_of
from ecgrasp.segment.params import SegmentParams
from ecgrasp.segment.segmenter import segment_frame
from ecgrasp.stages.segment import result_to_frame
from ecgrasp.transforms import apply_transform, invert_transform

OBJECT = Thing("box", (0.0, 0.0), (0.08, 0.06, 0.05))
# a gripper: a box whose bottom hangs 10 cm above the table, over the object
GRIPPER = Thing("box", (0.0, 0.0), (0.10, 0.04, 0.06), base_z=0.10)
BOARD_HALF = 0.35  # the board: a 70 cm square
# an object on the floor 5 cm below the board, beyond its edge
ON_FLOOR = Thing("box", (0.0, 0.46), (0.08, 0.08, 0.15), base_z=-0.05)


@functools.cache
def _segment(things, *, table_half=0.8, floor_z=None, extra=(), board_reject=True, yaw=0.0):
    T_tc = camera_pose()
    depth = render_depth(
        list(things),
        T_tc,
        noise_m=0.002,
        table_half_m=table_half,
        floor_z_m=floor_z,
        extra_tables_m=extra,
        table_yaw_rad=yaw,
        rng=0,
    )
    res = segment_frame(depth, KINECT_SD, rng=0, params=SegmentParams(board_reject=board_reject))
    return res, T_tc


def _in_scene(res, T_tc_true, xy_table):
    """Result table-frame (x, y) -> the renderer's table frame."""
    T = T_tc_true @ invert_transform(res.T_table_from_camera)
    xyz = np.column_stack([xy_table, np.zeros(len(xy_table))])
    return apply_transform(T, xyz)[:, :2]


def _footprint_centres(res, T_tc):
    c = [res.points_of(k)[:, :2].mean(axis=0) for k in res.ids]
    return _in_scene(res, T_tc, np.array(c).reshape(-1, 2))


def test_a_gripper_hanging_over_an_object_is_dropped_as_hanging():
    res, T_tc = _segment((OBJECT, GRIPPER))
    assert res.status == "ok"
    assert len(res.ids) == 1  # the object; the gripper is no object
    np.testing.assert_allclose(_footprint_centres(res, T_tc)[0], OBJECT.center_xy, atol=0.02)
    assert res.rejected is not None and len(res.rejected.reasons) == 1
    reason = str(res.rejected.reasons[0])
    assert reason.startswith("hanging: lowest point")
    assert abs(res.rejected.low_m[0] - GRIPPER.base_z) < 0.01
    # its points are kept for display, in the table frame, about 10-16 cm up
    z = res.rejected.points_table_m[:, 2]
    assert len(z) > 100 and z.min() > 0.09 and z.max() < 0.17
    # without the rule, the object took it in (footprints overlapping: one object, 16 cm tall)
    old = _segment((OBJECT, GRIPPER), board_reject=False)[0]
    assert len(old.ids) == 1 and old.points_table_m[:, 2].max() > 0.15


def test_an_object_on_the_floor_beyond_a_raised_board_is_dropped():
    # the board and a second one beside it, raised 5 cm on a floor; between them an object
    # stands on the floor, reaching 10 cm above the boards (inside the plane's hull)
    between = Thing("box", (0.45, 0.0), (0.08, 0.08, 0.15), base_z=-0.05)
    other = ((0.55, -0.35, 0.9, 0.35),)
    kw = {"table_half": BOARD_HALF, "floor_z": -0.05, "extra": other}
    res, T_tc = _segment((OBJECT, between), **kw)
    assert len(res.ids) == 1
    np.testing.assert_allclose(_footprint_centres(res, T_tc)[0], OBJECT.center_xy, atol=0.02)
    reasons = [str(r) for r in res.rejected.reasons]
    assert reasons == ["beyond the board's edge: it stands below the board's plane"]
    assert len(_segment((OBJECT, between), **kw, board_reject=False)[0].ids) == 2
    # one on the floor outside the plane's hull is cut by the pass-through, as before
    res, _ = _segment((OBJECT, ON_FLOOR), table_half=BOARD_HALF, floor_z=-0.05)
    assert len(res.ids) == 1


def test_an_object_past_the_end_of_the_tables_readings_is_dropped():
    # another, smaller table in the plane, 12 cm past the board's side (the plane's hull
    # takes it in): an object on it stands beyond the board's edge
    beyond = Thing("box", (0.6, 0.0), (0.08, 0.08, 0.10))
    other = ((0.47, -0.35, 0.8, 0.35),)
    res, T_tc = _segment((OBJECT, beyond), table_half=BOARD_HALF, extra=other)
    assert len(res.ids) == 1
    np.testing.assert_allclose(_footprint_centres(res, T_tc)[0], OBJECT.center_xy, atol=0.02)
    assert [str(r) for r in res.rejected.reasons] == ["beyond the board's edge"]


def test_the_board_outline_follows_the_board_and_not_the_floor():
    res, T_tc = _segment((OBJECT, ON_FLOOR), table_half=BOARD_HALF, floor_z=-0.05)
    outline = _in_scene(res, T_tc, res.board.outline_m)
    # the board's visible part: inside the 70 cm square (within two cells)
    assert np.abs(outline).max() < BOARD_HALF + 0.02
    # and most of it: the far corners are in view
    assert outline[:, 1].max() > BOARD_HALF - 0.02
    assert outline[:, 0].max() > BOARD_HALF - 0.02 and outline[:, 0].min() < -BOARD_HALF + 0.02


def test_the_default_workspace_lies_inside_the_board():
    res, T_tc = _segment((OBJECT,), table_half=BOARD_HALF, floor_z=-0.05)
    x0, y0, x1, y1 = res.workspace_table_m
    corners = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])
    got = _in_scene(res, T_tc, corners)
    # inside the board by the clearance (1 cm), to the cell's accuracy
    assert np.abs(got).max() <= BOARD_HALF - 0.01 + 0.003
    # and it is not a sliver: at least half the board's side each way
    assert x1 - x0 > BOARD_HALF and y1 - y0 > 0.6 * BOARD_HALF
    # inside the board's cells too
    r, c, ok = res.board.cells_of(corners * 0.999 + corners.mean(axis=0) * 0.001)
    assert ok.all() and res.board.mask[r, c].all()


def test_the_default_workspace_is_the_board_shrunk_by_the_clearance():
    # a 60 cm board turned by 35 degrees in the table frame (as uois frame 5's), nothing
    # beyond it: the default workspace is its outline shrunk by 1 cm, far larger than its
    # axis-aligned rectangle
    half, yaw = 0.3, np.deg2rad(35.0)
    res, T_tc = _segment((OBJECT,), table_half=half, yaw=yaw)
    poly = res.workspace_polygon_table_m
    assert poly is not None and len(poly) >= 4
    # the rectangle recorded with it is its bounding box (the field grid)
    np.testing.assert_allclose(res.workspace_table_m, [*poly.min(axis=0), *poly.max(axis=0)])
    # inside the true board by the clearance, less the board's cell accuracy (1 cm cells,
    # outline through the border cells' centres): rotate into the board's own frame
    got = _in_scene(res, T_tc, poly)
    c, s = np.cos(yaw), np.sin(yaw)
    q = got @ np.array([[c, -s], [s, c]])
    assert np.abs(q).max() <= half - 0.01 + 0.006
    # and the board's part in view, nearly all of it: area over 80 % of the shrunk square's
    area = 0.5 * abs(
        np.sum(poly[:, 0] * np.roll(poly[:, 1], -1) - np.roll(poly[:, 0], -1) * poly[:, 1])
    )
    assert area > 0.8 * (2 * (half - 0.01)) ** 2
    x0, y0, x1, y1 = workspace_of(res.board, clearance_m=0.01)
    assert area > 1.6 * (x1 - x0) * (y1 - y0)
    # the artifact records it
    meta = result_to_frame(
        res, index=0, log_time_ns=0, intrinsics={}, camera_frame_id="cam", source_log="x",
        n_detections=None,
    ).meta  # fmt: skip
    np.testing.assert_allclose(meta["workspace_polygon_table_m"], poly)


def test_the_board_shrunk_by_a_distance_keeps_that_distance_to_its_edges():
    rng = np.random.default_rng(5)
    for _ in range(5):
        t = rng.uniform(0, np.pi)
        R = np.array([[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]])
        # an L-shaped board, far from the origin
        L = np.array([[0, 0], [0.6, 0], [0.6, 0.25], [0.25, 0.25], [0.25, 0.5], [0, 0.5]])
        board = L @ R.T + rng.uniform(-2, 2, 2)
        d = rng.uniform(0.005, 0.03)
        e = erode_polygon(board, d)
        # every point of its edges (densely) inside the board, d to d + 6 mm from its edge
        k = np.linspace(0, 1, 20, endpoint=False)[:, None]
        pts = np.concatenate([a + k * (b - a) for a, b in zip(e, np.roll(e, -1, 0), strict=True)])
        gap = boundary_rho(pts, semi_axes_m=(1.0, 1.0), yaw_rad=0.0, polygon_m=board)
        assert points_inside(pts, board).all()
        assert gap.min() >= d - 1e-9 and np.median(gap) < d + 0.006
        # simplified: a slanted edge is one edge, not a staircase
        assert len(e) < 20
    assert erode_polygon(L * 0.05, 0.02) is None


def test_a_workspace_given_still_overrides_the_board():
    T_tc = camera_pose()
    depth = render_depth([OBJECT], T_tc, table_half_m=BOARD_HALF, floor_z_m=-0.05, rng=0)
    ws = (-0.5, -0.5, 0.5, 0.5)
    res = segment_frame(depth, KINECT_SD, rng=0, params=SegmentParams(workspace_m=ws))
    np.testing.assert_allclose(res.workspace_table_m, ws)
    assert res.workspace_polygon_table_m is None


def test_objects_on_a_table_with_the_board_rule_are_all_kept():
    things = (
        Thing("box", (-0.12, 0.0), (0.10, 0.06, 0.08)),
        Thing("cylinder", (0.0, 0.02), (0.07, 0.07, 0.12)),
        Thing("box", (0.12, -0.05), (0.08, 0.06, 0.05), yaw=0.4),
    )
    res, _ = _segment(things)
    assert len(res.ids) == 3 and len(res.rejected.reasons) == 0


def test_the_artifact_records_the_board_and_the_rejected_clusters():
    res, _ = _segment((OBJECT, GRIPPER))
    fr = result_to_frame(
        res, index=0, log_time_ns=0, intrinsics={}, camera_frame_id="cam", source_log="x",
        n_detections=None,
    )  # fmt: skip
    outline = np.asarray(fr.meta["board_outline_table_m"])
    assert outline.ndim == 2 and outline.shape[1] == 2 and len(outline) >= 3
    assert len(fr.meta["board_extent_table_m"]) == 4
    rej = fr.tables["rejected"]
    assert rej["reason"].tolist() == [str(res.rejected.reasons[0])]
    assert rej["id"].tolist() == [1] and rej["point_count"][0] == len(res.rejected.point_id)
    pts = fr.tables["rejected_points"]
    assert pts["point_table_m"].shape == (rej["point_count"][0], 3)
    assert pts["point_table_m"].dtype == np.float32 and (pts["rejected_id"] == 1).all()


def test_largest_rectangle_of_an_l_shape():
    m = np.zeros((6, 8), bool)
    m[0:6, 0:3] = True  # 18 cells
    m[3:6, 0:8] = True  # 24 cells
    assert largest_rectangle(m) == (3, 0, 6, 8)
    assert largest_rectangle(np.zeros((3, 3), bool)) == (0, 0, 0, 0)


def _largest_rectangle_by_stack(mask):
    """The row-by-row histogram stack scan (the reference): the first largest area met."""
    ny, nx = mask.shape
    heights = np.zeros(nx, dtype=np.int64)
    best = (0, 0, 0, 0, 0)
    for r in range(ny):
        heights = np.where(mask[r], heights + 1, 0)
        stack: list[int] = []
        h = [*heights.tolist(), 0]
        for c in range(nx + 1):
            while stack and h[stack[-1]] >= h[c]:
                top = stack.pop()
                left = stack[-1] + 1 if stack else 0
                if h[top] * (c - left) > best[0]:
                    best = (h[top] * (c - left), r + 1 - h[top], left, r + 1, c)
            stack.append(c)
    return best[1:]


def test_largest_rectangle_equals_the_stack_scan_ties_included():
    rng = np.random.default_rng(7)
    for t in range(1500):
        ny, nx = (int(v) for v in rng.integers(1, 14, 2))
        m = rng.random((ny, nx)) < rng.uniform(0.2, 1.0)
        if t % 5 == 0:
            m[:] = True  # every rectangle of the full width ties with others
        assert largest_rectangle(m) == _largest_rectangle_by_stack(m), m.astype(int)
    # a board-sized mask with a notch and a cut corner
    m = np.ones((150, 140), bool)
    m[:20, :50] = False
    m[100:, 90:] = False
    assert largest_rectangle(m) == _largest_rectangle_by_stack(m) == (20, 0, 150, 90)


def test_the_board_of_a_plane_cut_by_a_gap_is_the_larger_piece():
    # two coplanar pieces 20 cm apart: the board is the larger one
    y, x = np.mgrid[0:60, 0:100].astype(np.float32)
    xs = np.where(x < 70, x * 0.005, 0.55 + (x - 70) * 0.005)  # 0-0.35 m and 0.55-0.70 m
    pts = np.stack([xs, y * 0.005, np.zeros_like(xs)], axis=-1)
    b = support_surface(pts, np.ones(x.shape, bool))
    assert b.extent_m[2] < 0.36 and b.outline_m[:, 0].max() < 0.37
    assert b.distance_outside(np.array([[0.6, 0.1]]))[0] > 0.15
