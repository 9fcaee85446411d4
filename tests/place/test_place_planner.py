"""The planner: interference order, valid placements, statuses, resolution independence."""

import numpy as np
import pytest
from placement_scenes import WS, cluttered, table

from ecgrasp.field.ellipse import Ellipse
from ecgrasp.place.constraints import PlacementConstraints, check_placement
from ecgrasp.place.gripper import GripperParams
from ecgrasp.place.objects_table import objects_table_from_scene
from ecgrasp.place.plan import validate_plan
from ecgrasp.place.planner import (
    PixelOutsideImageError,
    PlannerParams,
    check_pixel_target,
    plan_placements,
    run_planner,
    scene_from_table,
    snap_pixel,
)
from ecgrasp.place.search import tie_pick
from ecgrasp.simulate import footprint_distance, footprint_inside, named_layout

WIDE = PlannerParams(
    interference="dt", gripper=GripperParams(max_opening_m=0.1)
)  # placement only: no simulated object refused
PAPER = PlannerParams(interference="dt")  # the paper's rule: every object within Dt is moved


def _plan(tab, target="apple", ws=WS, params=None, **kw):
    params = params or PlannerParams()
    p = plan_placements(tab, target=target, workspace_table_m=ws, params=params, **kw)
    validate_plan(p)
    return p


def _valid_against_truth(scene, plan, dt):
    """Every placement clear of every other true footprint, inside Wm; target free at the end."""
    objs = {o.id: o for o in scene.objects}
    for m in plan["moves"]:
        o = objs[m["object_id"]].moved(
            tuple(m["place"]["center_table_m"][:2]), m["place"]["yaw_rad"]
        )
        for k, other in objs.items():
            if k != o.id:
                assert footprint_distance(o.footprint(), other.footprint()) > 0
        assert footprint_inside(o.footprint(), scene.workspace_table_m)
        objs[o.id] = o
    t = objs[scene.target_id]
    for k, o in objs.items():
        if k != t.id:
            assert np.hypot(*(np.subtract(o.center_xy_table_m, t.center_xy_table_m))) >= dt - 1e-6


@pytest.mark.parametrize("name", ["experiment1", "experiment2", "experiment3"])
def test_experiment_layouts_move_exactly_the_objects_within_dt_in_distance_order(name):
    scene = named_layout(name)
    tab = objects_table_from_scene(scene)
    plan = _plan(
        tab, ws=scene.workspace_table_m, params=WIDE, T_base_from_table=scene.T_base_from_table
    )
    assert plan["status"] == "ok"
    within = sorted(
        (o["distance_to_target_m"], o["id"]) for o in plan["objects"] if o["interference"]
    )
    assert [m["object_id"] for m in plan["moves"]] == [i for _, i in within]
    for o in plan["objects"]:
        assert o["interference"] == (
            o["id"] != plan["target_id"] and o["distance_to_target_m"] < 0.15
        )
    _valid_against_truth(scene, plan, 0.15)
    for m in plan["moves"]:
        assert m["clearance_m"] >= 0.01 - 1e-6
        # base frame = table frame shifted by the table height
        np.testing.assert_allclose(
            np.subtract(m["place"]["center_base_m"], m["place"]["center_table_m"]),
            scene.T_base_from_table[:3, 3],
        )
    assert plan["grasp"]["object_id"] == scene.target_id


def test_experiment3_is_two_stages_cup_then_box():
    scene = named_layout("experiment3")
    plan = _plan(objects_table_from_scene(scene), ws=scene.workspace_table_m, params=WIDE)
    labels = {o["id"]: o["label"] for o in plan["objects"]}
    assert [labels[m["object_id"]] for m in plan["moves"]] == ["cup", "box"]


def test_an_interference_object_wider_than_the_gripper_is_refused():
    tab = table(
        [(1, "apple", 0.0, 0.0, 0.0, 0.07, 0.07, 0.07), (2, "box", 0.1, 0.0, 0.0, 0.14, 0.09, 0.1)]
    )
    plan = _plan(tab, params=PAPER)  # default gripper limit 0.085 m
    assert plan["status"] == "infeasible"
    assert plan["reason"] == (
        "object 2 (box) is 0.090 m wide, more than the gripper's 0.085 m: it cannot be grasped "
        "to clear the target"
    )
    assert plan["moves"] == []


def test_a_too_wide_target_is_refused():
    tab = table([(1, "box", 0.0, 0.0, 0.0, 0.2, 0.12, 0.1)])
    plan = _plan(tab, target="box", params=PAPER)
    assert plan["status"] == "infeasible"
    assert plan["reason"].startswith("the target, object 1 (box), is 0.120 m wide")
    # the gripper mode tries every yaw: 12 cm is the box's narrowest
    plan = _plan(tab, target="box")
    assert plan["status"] == "infeasible" and plan["interference"]["target_grasps_fit"] == 0
    assert plan["reason"].startswith("the target, object 1 (box), is 0.120 m across at its")
    assert plan["reason"].endswith("margin (0.0800 m), by 40.0 mm")


def test_a_target_a_fraction_of_a_millimetre_too_wide_says_by_how_much():
    # 80.3 mm reads 0.080 m at three decimals, as the 80 mm the margins leave: the reason says
    # by how much it is over
    tab = table([(1, "apple", 0.0, 0.0, 0.0, 0.0803, 0.0803, 0.08)], round_=[True])
    plan = _plan(tab, target="apple")
    assert plan["status"] == "infeasible"
    assert plan["reason"] == (
        "the target, object 1 (apple), is 0.080 m across at its narrowest, more than the "
        "gripper's 0.085 m opening less 2 x 0.0025 m margin (0.0800 m), by 0.3 mm"
    )
    # at 80.0 mm it fits
    tab = table([(1, "apple", 0.0, 0.0, 0.0, 0.08, 0.08, 0.08)], round_=[True])
    assert _plan(tab, target="apple")["status"] == "no_interference"


@pytest.mark.parametrize("seed", range(6))
def test_placements_agree_within_3_mm_at_2_5_and_10_mm(seed):
    tab, ws, _ = cluttered(seed)
    out = {}
    for res in (0.002, 0.005, 0.01):
        plan = _plan(
            tab,
            ws=ws,
            params=PlannerParams(
                resolution_m=res, interference="dt", gripper=GripperParams(max_opening_m=0.1)
            ),
        )
        out[res] = plan
    ref = out[0.002]
    for res in (0.005, 0.01):
        assert out[res]["status"] == ref["status"]
        assert [m["object_id"] for m in out[res]["moves"]] == [m["object_id"] for m in ref["moves"]]
        for a, b in zip(out[res]["moves"], ref["moves"], strict=True):
            d = np.hypot(
                *np.subtract(a["place"]["center_table_m"][:2], b["place"]["center_table_m"][:2])
            )
            assert d < 0.003, (seed, res, d)


@pytest.mark.parametrize("method", ["ellipse", "rect-apf", "rsc", "circle"])
def test_every_method_gives_placements_the_checker_accepts(method):
    for seed in range(4):
        tab, ws, scene_truth = cluttered(seed, n=7)
        res = run_planner(
            tab,
            target="apple",
            workspace_table_m=ws,
            params=PlannerParams(
                method=method, interference="dt", gripper=GripperParams(max_opening_m=0.1)
            ),
            rng=seed,
        )
        validate_plan(res.plan)
        assert res.plan["status"] in ("ok", "no_interference", "infeasible")
        scene = scene_from_table(tab)
        ells = list(scene.ellipses)
        t = res.plan["target_id"]
        rows = {int(i): k for k, i in enumerate(scene.ids)}
        for m in res.plan["moves"]:
            k = rows[m["object_id"]]
            e = ells[k].moved(
                tuple(m["place"]["center_table_m"][:2]),
                ells[k].yaw_rad + m["place"]["yaw_rad"] - m["pick"]["yaw_rad"],
            )
            others = [x for j, x in enumerate(ells) if j != k]
            c = PlacementConstraints(ws, ells[rows[t]].center_m, 0.15, 0.01)
            assert check_placement(e, others, c).ok
            ells[k] = e
        if res.plan["status"] == "ok":
            _valid_against_truth(scene_truth, res.plan, 0.15)


def test_ours_moves_less_than_rsc_on_average():
    ours, rsc = [], []
    for seed in range(8):
        tab, ws, _ = cluttered(seed, n=7)
        for method, acc in (("ellipse", ours), ("rsc", rsc)):
            p = _plan(
                tab,
                ws=ws,
                params=PlannerParams(
                    method=method, interference="dt", gripper=GripperParams(max_opening_m=0.1)
                ),
                rng=seed,
            )
            acc += [
                np.hypot(
                    *np.subtract(m["place"]["center_table_m"][:2], m["pick"]["center_table_m"][:2])
                )
                for m in p["moves"]
            ]
    assert len(ours) > 5
    assert np.mean(ours) < np.mean(rsc)


def test_no_interference_is_just_the_grasp():
    tab = table(
        [(1, "apple", 0.0, 0.0, 0.0, 0.07, 0.07, 0.07), (2, "cup", 0.3, 0.0, 0.0, 0.08, 0.08, 0.1)]
    )
    plan = _plan(tab)
    assert plan["status"] == "no_interference" and plan["moves"] == [] and plan["reason"] is None
    assert plan["grasp"]["center_table_m"] == pytest.approx([0.0, 0.0, 0.035])
    assert plan["grasp"]["grasp_width_m"] == pytest.approx(0.07)


@pytest.mark.parametrize(
    ("target", "reason"),
    [
        ("banana", "no object is labelled 'banana' (labels: apple, cup)"),
        ("id:7", "no object has id 7 (ids: 1, 2)"),
        (
            "pixel:1,1",
            "pixel (1, 1) is on no object (table or background); no object pixel within 8 px",
        ),
        ("pixel:5,6", "pixel (5, 6) has label 9, which no object has; no object pixel within 8 px"),
    ],
)
def test_target_not_found(target, reason):
    tab = table(
        [(1, "apple", 0.0, 0.0, 0.0, 0.07, 0.07, 0.07), (2, "cup", 0.1, 0.0, 0.0, 0.08, 0.08, 0.1)]
    )
    labels = np.zeros((10, 10), np.int32)
    labels[6, 5] = 9
    plan = _plan(tab, target=target, labels_image=labels)
    assert plan["status"] == "target_not_found"
    assert plan["reason"] == reason
    assert plan["target_id"] is None and plan["grasp"] is None and plan["moves"] == []


def test_target_by_label_takes_the_highest_score_and_by_pixel_the_object_under_it():
    tab = table(
        [(1, "cup", 0.0, 0.0, 0.0, 0.07, 0.07, 0.07), (2, "cup", 0.3, 0.0, 0.0, 0.08, 0.08, 0.1)],
        scores=[0.4, 0.9],
    )
    assert _plan(tab, target="cup")["target_id"] == 2
    labels = np.zeros((10, 10), np.int32)
    labels[2:4, 2:4] = 1
    assert _plan(tab, target="pixel:3,2", labels_image=labels)["target_id"] == 1
    assert _plan(tab, target="id:1")["target_id"] == 1


@pytest.mark.parametrize(
    ("target", "message"),
    [
        ("", "target is empty"),
        ("id:x", "expected id:N with an integer N"),
        ("pixel:1", "expected pixel:U,V with two numbers"),
        (
            "pixel:20,1",
            "target pixel (20, 1) is outside the 10x10 label image (u in 0..9, v in 0..9)",
        ),
    ],
)
def test_malformed_targets_raise(target, message):
    tab = table([(1, "apple", 0.0, 0.0, 0.0, 0.07, 0.07, 0.07)])
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)")):
        plan_placements(
            tab, target=target, workspace_table_m=WS, labels_image=np.zeros((10, 10), np.int32)
        )


def _mug_labels():
    """A 40x40 label image: a mug body (id 1) with a one-pixel-wide handle, a cup (id 2)."""
    labels = np.zeros((40, 40), np.int32)
    labels[10:20, 5:15] = 1  # body
    labels[12:18, 17] = 1  # thin handle, column 17 (column 16 is the gap inside it)
    labels[10:20, 28:36] = 2
    return labels


def test_a_pixel_two_off_a_thin_handle_snaps_to_the_mug():
    tab = table(
        [(1, "mug", 0.0, 0.0, 0.0, 0.07, 0.07, 0.07), (2, "cup", 0.3, 0.0, 0.0, 0.08, 0.08, 0.1)]
    )
    plan = _plan(tab, target="pixel:19,14", labels_image=_mug_labels())
    assert plan["target_id"] == 1 and plan["status"] != "target_not_found"
    assert plan["target_snap"] == {
        "pixel_px": [19, 14],
        "snapped_px": [17, 14],
        "distance_px": 2.0,
        "radius_px": 8.0,
        "object_id": 1,
        "warning": "target pixel (19, 14) is on no object; took object 1, whose nearest pixel "
        "(17, 14) is 2.0 px away (snap radius 8 px)",
    }
    # on the object itself: no snap recorded
    assert "target_snap" not in _plan(tab, target="pixel:17,14", labels_image=_mug_labels())


def test_a_snap_takes_the_nearest_object_within_the_radius_and_no_further():
    tab = table(
        [(1, "mug", 0.0, 0.0, 0.0, 0.07, 0.07, 0.07), (2, "cup", 0.3, 0.0, 0.0, 0.08, 0.08, 0.1)]
    )
    labels = _mug_labels()
    # (24, 15): 7 px from the handle, 4 px from the cup
    plan = _plan(tab, target="pixel:24,15", labels_image=labels)
    assert plan["target_id"] == 2 and plan["target_snap"]["distance_px"] == 4.0
    # (22, 30): every object pixel is more than 8 px away (the handle's end (17, 17): 13.9 px)
    plan = _plan(tab, target="pixel:22,30", labels_image=labels)
    assert plan["status"] == "target_not_found" and "target_snap" not in plan
    # a diagonal: (20, 22) is 5.8 px from the handle's end (17, 17), 6.7 px from the body's
    # corner (14, 19), 8.5 px from the cup's (28, 19)
    snap = snap_pixel(labels, 20, 22, [1, 2])
    assert snap.object_id == 1 and snap.snapped_px == (17, 17)
    assert snap.distance_px == pytest.approx(np.hypot(3, 5))


def test_a_snap_skips_labels_no_object_has_and_stops_at_the_image_border():
    labels = np.zeros((10, 10), np.int32)
    labels[0:3, 0:3] = 9  # a label the fit dropped (too few points)
    labels[0, 6] = 1
    assert snap_pixel(labels, 1, 1, [1]).snapped_px == (6, 0)
    assert snap_pixel(labels, 1, 1, [2]) is None
    assert snap_pixel(labels, 9, 9, [1], radius_px=8.0) is None  # (6, 0) is 9.5 px away


def test_check_pixel_target_names_the_image_size_and_ignores_other_targets():
    with pytest.raises(PixelOutsideImageError, match=r"outside the 640x480 label image"):
        check_pixel_target("pixel:640,0", 640, 480)
    with pytest.raises(PixelOutsideImageError, match=r"\(-1, 5\)"):
        check_pixel_target(" pixel:-1,5", 640, 480)
    check_pixel_target("pixel:639.4,479.4", 640, 480)  # rounds to (639, 479): inside
    check_pixel_target("apple", 1, 1)
    check_pixel_target("id:3", 1, 1)


def test_pixel_target_needs_a_label_image():
    tab = table([(1, "apple", 0.0, 0.0, 0.0, 0.07, 0.07, 0.07)])
    with pytest.raises(ValueError, match="needs the objects artifact's 'labels' image"):
        plan_placements(tab, target="pixel:1,1", workspace_table_m=WS)


def test_no_room_is_infeasible_with_the_reason():
    tab = table(
        [(1, "apple", 0.0, 0.0, 0.0, 0.07, 0.07, 0.07), (2, "cup", 0.1, 0.0, 0.0, 0.08, 0.08, 0.1)]
    )
    plan = _plan(tab, ws=(-0.15, -0.15, 0.15, 0.15), params=PAPER)
    assert plan["status"] == "infeasible"
    assert plan["reason"].startswith("no valid placement for object 2 (cup)")


def test_free_yaw_turns_an_object_that_only_fits_turned():
    # a 12 cm strip: the box (0.12 × 0.04) lies across it and fits only along it
    tab = table(
        [
            (1, "apple", 0.0, 0.0, 0.0, 0.05, 0.05, 0.05),
            (2, "box", 0.08, 0.0, np.pi / 2, 0.12, 0.04, 0.1),
        ]
    )
    ws = (-0.6, -0.06, 0.6, 0.06)
    keep = _plan(tab, ws=ws, params=PAPER)
    assert keep["status"] == "infeasible"
    free = _plan(tab, ws=ws, params=PlannerParams(interference="dt", place_yaw="free"))
    assert free["status"] == "ok"
    assert abs(np.sin(free["moves"][0]["place"]["yaw_rad"])) < 0.3


def test_the_moved_object_repels_in_the_next_stage():
    scene = named_layout("experiment3")
    res = run_planner(
        objects_table_from_scene(scene),
        target="apple",
        workspace_table_m=scene.workspace_table_m,
        params=WIDE,
    )
    s1, s2 = res.stages
    cup = s1.grasped_id
    f2 = {f.object_id: f for f in s2.fields}
    assert f2[cup].kind == "repulsive"
    np.testing.assert_allclose(
        f2[cup].ellipse.center_m, res.plan["moves"][0]["place"]["center_table_m"][:2]
    )
    assert f2[s2.grasped_id].kind == "attractive"


def test_rsc_is_reproducible_with_its_seed():
    tab, ws, _ = cluttered(3, n=7)
    params = PlannerParams(
        method="rsc", interference="dt", gripper=GripperParams(max_opening_m=0.1)
    )
    a = _plan(tab, ws=ws, params=params, rng=5)
    b = _plan(tab, ws=ws, params=params, rng=5)
    assert a["moves"]
    assert a["moves"] == b["moves"]


def test_equal_minima_go_to_the_closest():
    values = np.array([3.0, 1.0, 1.0, 1.0 + 1e-9, 2.0])
    d2 = np.array([0.0, 4.0, 1.0, 0.5, 0.0])
    assert tie_pick(values, d2) == 3


def test_placement_is_at_least_dt_from_the_target_and_near_the_object():
    tab = table(
        [(1, "apple", 0.0, 0.0, 0.0, 0.07, 0.07, 0.07), (2, "cup", 0.1, 0.0, 0.0, 0.08, 0.08, 0.1)]
    )
    m = _plan(tab, params=PAPER)["moves"][0]
    p = np.array(m["place"]["center_table_m"][:2])
    assert np.hypot(*p) >= 0.15 - 1e-6
    # alone on the table, it moves straight away from the target, hardly further than needed
    assert abs(p[1]) < 1e-3 and 0.15 <= p[0] < 0.2


@pytest.mark.parametrize(
    ("mutate", "message"),
    [
        (lambda t: t.pop("size_m"), "objects table lacks column(s) size_m"),
        (lambda t: t.__setitem__("size_m", np.zeros((2, 2))), "objects column size_m has shape"),
        (lambda t: t.__setitem__("id", np.array([1, 1], np.int32)), "duplicate ids"),
        (lambda t: t.__setitem__("ellipse_semi_axes_m", np.zeros((2, 2))), "invalid ellipse"),
    ],
)
def test_malformed_objects_tables_raise(mutate, message):
    tab = table(
        [(1, "apple", 0.0, 0.0, 0.0, 0.07, 0.07, 0.07), (2, "cup", 0.1, 0.0, 0.0, 0.08, 0.08, 0.1)]
    )
    mutate(tab)
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)")):
        plan_placements(tab, target="apple", workspace_table_m=WS)


@pytest.mark.parametrize(
    ("kw", "message"),
    [
        ({"method": "magic"}, "method must be one of"),
        ({"place_yaw": "any"}, "place_yaw must be 'keep' or 'free'"),
        ({"dt_m": 0.0}, "dt_m must be finite and > 0"),
        ({"clearance_m": -1.0}, "clearance_m must be finite and ≥ 0"),
    ],
)
def test_bad_parameters_raise(kw, message):
    with pytest.raises(ValueError, match=message):
        PlannerParams(**kw)


def test_bad_workspace_raises():
    tab = table([(1, "apple", 0.0, 0.0, 0.0, 0.07, 0.07, 0.07)])
    with pytest.raises(ValueError, match="workspace must be xmin,ymin,xmax,ymax"):
        plan_placements(tab, target="apple", workspace_table_m=(0, 0, -1, 1))


def test_ellipse_helper_is_consistent_with_the_table():
    tab = table([(1, "box", 0.1, 0.2, 0.3, 0.1, 0.04, 0.07)])
    e = scene_from_table(tab).ellipses[0]
    ref = Ellipse.from_rectangle((0.1, 0.2), (0.05, 0.02), 0.3)
    assert e.semi_axes_m == pytest.approx(ref.semi_axes_m)
    for corner in tab["corners_table_m"][0]:
        assert e.rho(corner) == pytest.approx(1.0)


def test_an_empty_objects_table_means_target_not_found():
    from ecgrasp.stages.fit import empty_objects_table

    plan = _plan(empty_objects_table(), target="apple")
    assert plan["status"] == "target_not_found"
    assert plan["reason"] == "no object is labelled 'apple' (labels: none)"
    assert plan["objects"] == []
