"""A polygonal workspace (the board shrunk by the clearance): a rotated board accepts what its
axis-aligned inscribed rectangle refuses and refuses a footprint over its edge; the grid mask,
the checker and the planner all take it; an explicit rectangle still wins."""

import numpy as np
import pytest

from ecgrasp.field.ellipse import Ellipse
from ecgrasp.place.constraints import (
    PlacementConstraints,
    check_placement,
    feasible_mask,
    feasible_points,
    inside_workspace,
)
from ecgrasp.place.planner import PlannerParams, run_planner
from ecgrasp.place.workspace_polygon import (
    as_polygon,
    boundary_rho,
    ellipses_inside,
    points_inside,
)
from ecgrasp.segment.board import largest_rectangle

YAW = np.deg2rad(35.0)
CENTRE = np.array([0.4, 0.9])  # far from the origin


def _rot(t: float) -> np.ndarray:
    return np.array([[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]])


# a 60 x 40 cm board turned by 35 degrees in the table frame (counter-clockwise)
BOARD = np.array([[-0.3, -0.2], [0.3, -0.2], [0.3, 0.2], [-0.3, 0.2]]) @ _rot(YAW).T + CENTRE
BBOX = (*BOARD.min(axis=0), *BOARD.max(axis=0))
# a nonconvex one: an L
ELL = np.array([[0, 0], [0.5, 0], [0.5, 0.2], [0.2, 0.2], [0.2, 0.6], [0, 0.6]]) + np.array([1, -2])


def _inscribed_rectangle(poly: np.ndarray, cell: float = 0.002) -> tuple[float, ...]:
    """The largest axis-aligned rectangle inside ``poly`` (to a cell; what the old default
    workspace of a board was)."""
    lo = poly.min(axis=0)
    nx, ny = np.ceil((poly.max(axis=0) - lo) / cell).astype(int)
    xs, ys = lo[0] + cell * np.arange(nx + 1), lo[1] + cell * np.arange(ny + 1)
    inside = points_inside(np.stack(np.meshgrid(xs, ys), -1).reshape(-1, 2), poly)
    # a cell is in when its four corners are (the polygon is convex)
    m = inside.reshape(ny + 1, nx + 1)
    cells = m[:-1, :-1] & m[1:, :-1] & m[:-1, 1:] & m[1:, 1:]
    r0, c0, r1, c1 = largest_rectangle(cells)
    return (xs[c0], ys[r0], xs[c1], ys[r1])


def _boundary(e: Ellipse, n: int = 64) -> np.ndarray:
    t = 2 * np.pi * np.arange(n) / n
    R = _rot(e.yaw_rad)
    return e.center + (np.column_stack([e.a * np.cos(t), e.b * np.sin(t)]) @ R.T)


def test_a_rotated_board_holds_a_footprint_its_axis_aligned_rectangle_refuses():
    rect = _inscribed_rectangle(BOARD)
    # the old workspace: far smaller than the board (0.24 m2)
    assert (rect[2] - rect[0]) * (rect[3] - rect[1]) < 0.5 * 0.24
    # a 12 x 6 cm footprint along the board's long side, near its end: on the board
    p = CENTRE + _rot(YAW) @ np.array([0.2, 0.0])
    e = Ellipse(tuple(p), (0.06, 0.03), YAW)
    assert inside_workspace(e, BBOX, BOARD)
    assert not inside_workspace(e, rect)
    assert points_inside(_boundary(e), BOARD).all()
    # the same footprint moved out until it sticks over the board's short edge: refused,
    # although its centre is still on the board and it is inside the bounding box
    q = CENTRE + _rot(YAW) @ np.array([0.27, 0.0])
    out = Ellipse(tuple(q), (0.06, 0.03), YAW)
    assert points_inside(q[None], BOARD)[0] and inside_workspace(out, BBOX)
    assert not inside_workspace(out, BBOX, BOARD)
    assert not points_inside(_boundary(out), BOARD).all()
    # the checker names the constraint
    c = PlacementConstraints(BBOX, (0.0, 0.0), 0.15, 0.01, BOARD)
    assert check_placement(e, [], c).ok
    assert check_placement(out, [], c).reason == "footprint is not inside the workspace"


def test_inside_the_polygon_is_exact_at_its_edge():
    # a circle of radius r tangent to the board's long edge from inside: in; 1 um over: out
    r = 0.05
    n = _rot(YAW) @ np.array([0.0, 1.0])  # outward normal of the edge y' = +0.2
    edge_mid = CENTRE + 0.2 * n
    for gap, want in ((1e-6, True), (-1e-6, False)):
        e = Ellipse(tuple(edge_mid - (r + gap) * n), (r, r), 0.0)
        assert inside_workspace(e, BBOX, BOARD) is want


@pytest.mark.parametrize("poly", [BOARD, ELL], ids=["rotated-rectangle", "L"])
def test_the_exact_test_agrees_with_dense_boundary_samples(poly):
    rng = np.random.default_rng(3)
    lo, hi = poly.min(axis=0) - 0.05, poly.max(axis=0) + 0.05
    agree = 0
    for _ in range(400):
        a = rng.uniform(0.01, 0.12)
        b = rng.uniform(0.3, 1.0) * a
        yaw = rng.uniform(-np.pi, np.pi)
        c = rng.uniform(lo, hi)
        e = Ellipse(tuple(c), (a, b), yaw)
        got = ellipses_inside(c[None], semi_axes_m=(a, b), yaw_rad=yaw, polygon_m=poly)[0]
        sampled = points_inside(_boundary(e, 2048), poly).all() and points_inside(c[None], poly)[0]
        rho = boundary_rho(c[None], semi_axes_m=(a, b), yaw_rad=yaw, polygon_m=poly)[0]
        if abs(rho - 1.0) > 1e-3:  # away from tangency the two must agree
            assert got == sampled
            agree += 1
    assert agree > 300


def test_the_notch_of_an_l_is_outside():
    # a footprint in the L's missing corner, though inside its bounding box: refused
    e = Ellipse((1.35, -1.6), (0.05, 0.03), 0.0)
    assert inside_workspace(e, (*ELL.min(axis=0), *ELL.max(axis=0)))
    assert not inside_workspace(e, (*ELL.min(axis=0), *ELL.max(axis=0)), ELL)
    assert inside_workspace(Ellipse((1.1, -1.6), (0.05, 0.03), np.pi / 2), (-9, -9, 9, 9), ELL)


def test_the_grid_mask_and_the_scattered_test_follow_the_polygon():
    others = [Ellipse(tuple(CENTRE + np.array([0.05, 0.02])), (0.05, 0.03), 0.3)]
    c = PlacementConstraints(BBOX, tuple(CENTRE - np.array([0.1, 0.1])), 0.1, 0.01, BOARD)
    xs = np.arange(BBOX[0], BBOX[2], 0.005)
    ys = np.arange(BBOX[1], BBOX[3], 0.005)
    shape = dict(semi_axes_m=(0.06, 0.03), yaw_rad=0.4)
    m = feasible_mask(xs, ys, others=others, constraints=c, **shape)
    X, Y = np.meshgrid(xs, ys)
    ok, _ = feasible_points(
        np.column_stack([X.ravel(), Y.ravel()]), others=others, constraints=c, **shape
    )
    np.testing.assert_array_equal(m.ravel(), ok)
    assert m.sum() > 1000
    # every accepted centre passes the checker; most of the cells the rectangle alone
    # accepts but the polygon does not fail it for the workspace
    iy, ix = np.nonzero(m)
    for k in np.random.default_rng(0).choice(len(iy), 200, replace=False):
        e = Ellipse((xs[ix[k]], ys[iy[k]]), shape["semi_axes_m"], shape["yaw_rad"])
        assert check_placement(e, others, c).ok
    rect_only = feasible_mask(
        xs,
        ys,
        others=others,
        constraints=PlacementConstraints(BBOX, c.target_center_m, 0.1, 0.01),
        **shape,
    )
    assert (m <= rect_only).all() and rect_only.sum() > 1.5 * m.sum()


def test_the_relaxed_mask_keeps_every_centre_near_a_valid_one():
    shape = dict(semi_axes_m=(0.06, 0.03), yaw_rad=-0.2)
    h = 0.004
    c = PlacementConstraints(BBOX, (-5.0, -5.0), 0.1, 0.01, BOARD)
    relaxed = PlacementConstraints(
        BBOX, (-5.0, -5.0), 0.1, 0.01, BOARD, workspace_polygon_slack_m=h
    )
    xs = np.arange(BBOX[0], BBOX[2], 0.002)
    ys = np.arange(BBOX[1], BBOX[3], 0.002)
    m = feasible_mask(xs, ys, constraints=c, **shape)
    r = feasible_mask(xs, ys, constraints=relaxed, **shape)
    assert (m <= r).all() and r.sum() > m.sum()
    # a centre moved by h off a valid one passes the relaxed test
    iy, ix = np.nonzero(m)
    rng = np.random.default_rng(1)
    t = rng.uniform(0, 2 * np.pi, len(iy))
    p = np.column_stack([xs[ix] + h * np.cos(t), ys[iy] + h * np.sin(t)])
    assert ellipses_inside(p, polygon_m=BOARD, slack_m=h, **shape).all()


def test_polygon_validation_names_the_argument():
    with pytest.raises(ValueError, match="workspace_polygon_table_m must be an"):
        PlacementConstraints(BBOX, (0.0, 0.0), 0.1, 0.01, [[0.0, 0.0], [1.0, 1.0]])
    with pytest.raises(ValueError, match="zero area"):
        as_polygon([[0, 0], [1, 1], [2, 2]], name="p")
    c = PlacementConstraints(BBOX, (0.0, 0.0), 0.1, 0.01, BOARD)
    assert c.workspace_polygon_table_m == tuple(map(tuple, BOARD))
    assert hash(c) == hash(PlacementConstraints(BBOX, (0.0, 0.0), 0.1, 0.01, BOARD.tolist()))


def _objects(rows):
    """An objects table of (id, x, y, length, width, height, yaw) rows (box footprints)."""
    n = len(rows)
    a = np.array(rows, dtype=np.float64)
    half = a[:, 3:5] / 2
    return {
        "id": a[:, 0].astype(np.int32),
        "label": np.array(["target"] + ["box"] * (n - 1)),
        "source": np.array(["clustered"] * n),
        "score": np.full(n, np.nan, np.float32),
        "center_table_m": np.column_stack([a[:, 1:3], a[:, 5] / 2]),
        "yaw_rad": a[:, 6],
        "size_m": a[:, 3:6],
        "ellipse_center_m": a[:, 1:3],
        "ellipse_semi_axes_m": np.sqrt(2.0) * half,
        "ellipse_yaw_rad": a[:, 6],
    }


def test_the_planner_places_on_the_rotated_board_where_the_rectangle_refuses():
    # target at the board's centre; a long box (24 x 6 cm) along the board beside it fits
    # outside the Dt disc only across the board, near its long edge: outside the board's
    # axis-aligned inscribed rectangle, whose valid centres all lie within Dt of the target
    across = _rot(YAW) @ np.array([0.0, 1.0])
    t = CENTRE
    rows = [(1, *t, 0.05, 0.05, 0.1, YAW), (2, *(t - 0.09 * across), 0.24, 0.06, 0.1, YAW)]
    objects = _objects(rows)
    params = PlannerParams(interference="dt")
    rect = _inscribed_rectangle(BOARD)
    old = run_planner(objects, target="id:1", workspace_table_m=rect, params=params).plan
    new = run_planner(
        objects,
        target="id:1",
        workspace_table_m=BBOX,
        workspace_polygon_table_m=BOARD,
        params=params,
    ).plan
    assert old["status"] == "infeasible" and "no valid placement" in old["reason"]
    assert new["status"] == "ok", new["reason"]
    assert new["parameters"]["workspace_polygon_table_m"] == BOARD.tolist()
    assert old["parameters"]["workspace_polygon_table_m"] is None
    for mv in new["moves"]:
        e = Ellipse(
            tuple(mv["place"]["center_table_m"][:2]), (0.0354, 0.0283), mv["place"]["yaw_rad"]
        )
        assert points_inside(_boundary(e), BOARD).all()
    # exactly, too: in the ellipse's own metric the board's edges are at least 1 away
    rho = boundary_rho(
        np.array([m["place"]["center_table_m"][:2] for m in new["moves"]]),
        semi_axes_m=tuple(objects["ellipse_semi_axes_m"][1]),
        yaw_rad=YAW,
        polygon_m=BOARD,
    )
    assert (rho >= 1.0 - 1e-9).all()


def test_every_method_keeps_to_the_polygon():
    along = _rot(YAW) @ np.array([1.0, 0.0])
    t = CENTRE
    rows = [(1, *t, 0.05, 0.05, 0.1, 0.0), (2, *(t + 0.07 * along), 0.06, 0.04, 0.1, 0.5)]
    objects = _objects(rows)
    for method in ("ellipse", "rect-apf", "rsc", "circle"):
        plan = run_planner(
            objects,
            target="id:1",
            workspace_table_m=BBOX,
            workspace_polygon_table_m=BOARD,
            params=PlannerParams(method=method, interference="dt"),
            rng=0,
        ).plan
        assert plan["status"] == "ok", (method, plan["reason"])
        mv = plan["moves"][0]["place"]
        e = Ellipse(
            tuple(mv["center_table_m"][:2]), (0.06 / np.sqrt(2), 0.04 / np.sqrt(2)), mv["yaw_rad"]
        )
        assert inside_workspace(e, BBOX, BOARD), method
