"""The sphere rule fires only on objects round in every view (issue 16, part 5).

Rendered with the simulator's Kinect v2 model (``viewed_objects.py``): lying bottles and cans,
boxes, balls, at several yaws, positions and camera poses; and the real frames whose objects
the rule once took for balls (an upright mustard bottle, a tapered cup).
"""

import json
import math

import numpy as np
import pytest
import shared_data
from viewed_objects import object_points

from ecgrasp.fit.footprint import fit_footprint, fit_footprints
from ecgrasp.fit.sphere import ROUND_MAX_ASPECT, ROUND_MIN_EXTENT, sphere_footprint
from ecgrasp.simulate.scene import SceneObject
from ecgrasp.stats import upper_quantile

EYES = [(-0.15, 0.0, 0.70), (-0.15, 0.1, 0.45), (0.2, 0.1, 0.9), (-0.5, -0.05, 0.6)]
PLACES = [((-0.3, -0.45), 0.0), ((0.0, -0.6), 0.7), ((-0.15, -0.4), -1.2), ((-0.35, -0.6), 1.57)]


def _top(points):
    return upper_quantile(points[:, 2], 0.005)  # fit_footprint's height without a noise sigma


def _is_sphere_fit(points):
    """Whether fit_footprint (and fit_footprints, the same) completed the object as a ball."""
    f = fit_footprint(points)
    (g,) = fit_footprints(points, np.array([0]), np.array([len(points)]))
    assert np.array_equal(f.size_m, g.size_m) and f.yaw_rad == g.yaw_rad
    is_sphere = sphere_footprint(points, _top(points)) is not None
    # the footprint says so: round (the gripper's width is its diameter at every yaw)
    assert f.round_ == g.round_ == is_sphere
    return is_sphere


@pytest.mark.parametrize(
    ("label", "length_m", "diameter_m"),
    [("bottle", 0.22, 0.065), ("mustard", 0.19, 0.09), ("can", 0.122, 0.066), ("short", 0.1, 0.08)],
)
def test_a_lying_cylinder_is_never_a_sphere(label, length_m, diameter_m):
    for k, ((xy, yaw), eye) in enumerate(zip(PLACES, EYES, strict=True)):
        obj = SceneObject(1, label, "box", xy, yaw, (length_m, diameter_m, diameter_m), (0.8,) * 3)
        pts = object_points(obj, eye_table_m=eye, lying=True, rng=k)
        assert len(pts) > 300
        assert not _is_sphere_fit(pts), (label, xy, yaw, eye)
        f = fit_footprint(pts)
        assert f.size_m[0] >= 1.1 * f.size_m[1]  # its rectangle, along its length


def test_the_limits_leave_room_for_a_ball_seen_from_the_horizon():
    # one view of a ball from low down shows its front half: a half disc, 2:1, as wide as the
    # ball; the mustard faces of the real frames were 0.47-0.55 of their sphere's diameter
    assert ROUND_MAX_ASPECT >= 2.0 and 0.55 < ROUND_MIN_EXTENT < 0.74


@pytest.mark.parametrize(
    "size_m", [(0.14, 0.07, 0.06), (0.19, 0.07, 0.27), (0.08, 0.075, 0.08), (0.2, 0.09, 0.09)]
)
def test_a_box_is_never_a_sphere(size_m):
    for k, ((xy, yaw), eye) in enumerate(zip(PLACES, EYES, strict=True)):
        obj = SceneObject(1, "box", "box", xy, yaw, size_m, (0.3, 0.5, 0.8))
        pts = object_points(obj, eye_table_m=eye, rng=10 + k)
        assert not _is_sphere_fit(pts), (size_m, xy, yaw, eye)


@pytest.mark.parametrize("diameter_m", [0.07, 0.08, 0.12])
def test_a_ball_is_still_a_sphere(diameter_m):
    # the camera 0.45 m high (EYES[1]) sees the balls 0.6 m away too low: their fit was never
    # taken (the centre-height and diameter tests), before the roundness tests as after
    views = [(xy, eye) for xy, _ in PLACES for eye in EYES if eye[2] > 0.5]
    for k, (xy, eye) in enumerate(views):
        obj = SceneObject(1, "apple", "sphere", xy, 0.0, (diameter_m,) * 3, (0.7, 0.1, 0.1))
        pts = object_points(obj, eye_table_m=eye, rng=20 + k)
        fit = sphere_footprint(pts, _top(pts))
        assert fit is not None, (diameter_m, xy, eye)
        c_xy, r = fit
        assert np.hypot(*(c_xy - xy)) < 0.15 * diameter_m
        # (loose: the rim's flying pixels, which the segmentation drops, are kept here)
        assert r == pytest.approx(diameter_m / 2, rel=0.25)
        f = fit_footprint(pts)
        assert f.yaw_rad == 0.0 and f.size_m[0] == f.size_m[1]  # the square around the ball
        assert f.round_


def _hidden_at_the_side(points, eye_table_m, share):
    """The points left of ``share`` of them hidden by a nearer object's vertical edge beside
    the line of sight: those whose bearing from the eye (in the table plane) is furthest to
    one side."""
    eye = np.asarray(eye_table_m)
    ahead = (points.mean(axis=0) - eye)[:2]
    ahead /= np.linalg.norm(ahead)
    rel = points[:, :2] - eye[:2]
    bearing = (rel @ [-ahead[1], ahead[0]]) / (rel @ ahead)
    return points[bearing > np.quantile(bearing, share)]


@pytest.mark.parametrize(
    ("eye", "share"),
    [
        ((-0.15, 0.0, 0.70), 0.7),
        ((-0.15, 0.0, 0.70), 0.75),
        ((-0.5, -0.05, 0.6), 0.65),
        ((-0.15, 0.0, 0.70), 0.85),
        ((-0.15, 0.1, 0.45), 0.7),
        ((-0.15, 0.1, 0.45), 0.8),
    ],
)
def test_a_ball_mostly_hidden_behind_a_nearer_object_is_still_a_ball(eye, share):
    # a 10 cm ball with 65-85 % of its points hidden at the side: its points lie on the sphere,
    # but their footprint is more than ROUND_MAX_ASPECT times as long as wide (the first three:
    # rectangles of the sliver before ROUND_MAX_ASPECT_TIGHT), or shorter than ROUND_MIN_EXTENT
    # of the diameter or spans less than 100° around the centre (the last three: rectangles of
    # the cap before ROUND_MIN_EXTENT_TIGHT and ROUND_TIGHT_MIN_SPAN_RAD)
    obj = SceneObject(1, "ball", "sphere", (-0.2, -0.5), 0.3, (0.1,) * 3, (0.7, 0.1, 0.1))
    pts = _hidden_at_the_side(object_points(obj, eye_table_m=eye, rng=1), eye, share)
    f = fit_footprint(pts)
    assert f.round_ and abs(f.size_m[1] - 0.1) < 0.002
    assert np.hypot(*(f.center_m[:2] - (-0.2, -0.5))) < 0.002


@pytest.mark.parametrize("shape", ["cylinder", "box"])
def test_a_cup_or_a_box_partly_hidden_is_no_ball(shape):
    for size in (0.07, 0.1):
        dims = (size, size, 0.1) if shape == "cylinder" else (size,) * 3
        obj = SceneObject(1, "x", shape, (-0.2, -0.5), 0.3, dims, (0.7, 0.1, 0.1))
        for eye in EYES:
            pts = object_points(obj, eye_table_m=eye, rng=1)
            for share in (0.55, 0.65, 0.75, 0.85):
                f = fit_footprint(_hidden_at_the_side(pts, eye, share))
                assert not f.round_, (shape, size, eye, share)


def _sphere_points(rng, n, radius_m, center):
    v = rng.normal(size=(n, 3))
    v /= np.linalg.norm(v, axis=1)[:, None]
    return np.asarray(center) + radius_m * v


def test_a_strip_of_a_sphere_surface_is_not_round():
    # points exactly on a 8 cm ball but only a 4 cm wide strip of it (over its top, from the
    # front to the back): every test on the fitted sphere passes, the footprint is ~3.9:1
    rng = np.random.default_rng(0)
    p = _sphere_points(rng, 20_000, 0.08, [0.1, -0.4, 0.08])
    p = p[(np.abs(p[:, 0] - 0.1) < 0.02) & (p[:, 2] > 0.02)]
    p += rng.normal(scale=5e-4, size=p.shape)
    assert sphere_footprint(p, _top(p)) is None
    ball = _sphere_points(rng, 6000, 0.08, [0.1, -0.4, 0.08])
    ball = ball[ball[:, 2] > 0.02] + rng.normal(scale=5e-4, size=(np.sum(ball[:, 2] > 0.02), 3))
    assert sphere_footprint(ball, _top(ball)) is not None


def test_a_ball_whose_tenth_stands_off_its_sphere_is_not_round():
    # a cup's rim and inside: 20 % of the points 30 % of the radius outside the sphere through
    # the rest; the median residual passes, the 90th percentile does not
    rng = np.random.default_rng(1)
    c = np.array([0.0, -0.5, 0.04])
    p = _sphere_points(rng, 6000, 0.04, c)
    p = p[p[:, 2] > 0.015]
    off = rng.random(len(p)) < 0.2
    p[off] = c + (p[off] - c) * 1.3
    p[:, 2] = np.maximum(p[:, 2], 0.0)
    assert sphere_footprint(p, _top(p)) is None


def _uois(i):
    from ecgrasp.camera import CameraIntrinsics

    cp = json.loads((shared_data.UOIS / "camera_params.json").read_text())
    K = CameraIntrinsics(640, 480, cp["fx"], cp["fy"], cp["x_offset"], cp["y_offset"])
    d = np.load(shared_data.UOIS / f"image_{i:04d}.npy", allow_pickle=True).item()
    return d["depth"].astype(np.float32) / 1000.0, K, d["rgb"]


def _graspnet(name):
    from ecgrasp.camera import CameraIntrinsics

    d = np.load(shared_data.GRASPNET_DIR / f"{name}.npy", allow_pickle=True, encoding="latin1")
    d = d.item()
    Km = d["intrinsics_matrix"]
    K = CameraIntrinsics(640, 480, Km[0, 0], Km[1, 1], Km[0, 2], Km[1, 2])
    return d["depth"], K, d["image"]


def _object_at(frame, u, v):
    from ecgrasp.segment.segmenter import segment_frame
    from ecgrasp.stages.fit import fit_objects

    depth, K, rgb = frame
    res = segment_frame(depth, K, rng=0, rgb=rgb)
    k = int(res.labels[v, u])
    assert k > 0
    tab = fit_objects(
        res.points_table_m,
        res.point_object_id,
        {"id": np.asarray(res.ids, np.int32)},
        T_base_from_table=None,
        noise_sigma_m=float(res.plane_rms_m),
    )
    i = list(tab["id"]).index(k)
    return {key: tab[key][i] for key in ("size_m", "yaw_rad")}


def _not_completed_as_a_ball(obj):
    length, width, _ = obj["size_m"]
    return not (length == width and obj["yaw_rad"] == 0.0)


@pytest.mark.realdata
@pytest.mark.parametrize(
    ("frame", "uv", "what"),
    [
        ("graspnet:mustard", (418, 230), "mustard bottle"),
        ("uois:1", (281, 176), "upright mustard bottle (was a 0.178 m sphere)"),
        ("uois:0", (286, 109), "mustard bottle"),
    ],
)
def test_real_mustard_bottles_are_not_spheres(frame, uv, what):
    # (frame 7's tapered cup, once a 0.085 m sphere, is rejected too, by its 90th-percentile
    # residual, 0.186 radii against 0.18: too close a call to pin down here)
    kind, name = frame.split(":")
    fr = _graspnet(name) if kind == "graspnet" else _uois(int(name))
    obj = _object_at(fr, *uv)
    assert _not_completed_as_a_ball(obj), what
    # its rectangle: the bottle's width, not a 17 cm square
    assert obj["size_m"][1] < 0.1 and not math.isclose(obj["size_m"][0], obj["size_m"][1])
