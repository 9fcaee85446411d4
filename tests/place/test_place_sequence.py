"""Grasp-aware interference: the moving sequence, and plans checked on the true scenes."""

import numpy as np
import pytest
from placement_scenes import WS, table

from ecgrasp.place.plan import validate_plan
from ecgrasp.place.planner import PlannerParams, plan_placements
from ecgrasp.place.sequence import search_sequences
from ecgrasp.simulate import named_layout, random_layout
from ecgrasp.simulate.grasp_check import grasp_collisions, placements_clear

F = frozenset


def test_nothing_in_the_way_is_zero_moves():
    res = search_sequences([F({1}), F()], {1: [F()]})
    assert [c.order for c in res.candidates] == [()] and res.candidates[0].target_grasps == (1,)


def test_a_blocker_of_a_blocker_goes_first():
    # 1 blocks the target's only grasp; 1's only grasp is blocked by 2; 2 is free
    res = search_sequences([F({1})], {1: [F({2})], 2: [F()]})
    assert res.exact and [c.order for c in res.candidates] == [(2, 1)]


def test_the_fewest_moves_win_over_the_nearest_grasp():
    # grasp 0 needs 1 (blocked by 2 and 3), grasp 1 needs 4 alone
    res = search_sequences(
        [F({1}), F({4})],
        {1: [F({2, 3})], 2: [F()], 3: [F()], 4: [F()]},
        priority={1: 0.05, 2: 0.1, 3: 0.1, 4: 0.2},
    )
    assert [(c.order, c.target_grasps) for c in res.candidates] == [((4,), (1,))]


def test_an_object_that_cannot_be_grasped_stays_and_its_grasps_are_not_taken():
    # 5 cannot be grasped (no grasp): grasp 0 of the target is out; grasp 1 needs 1 and 2
    res = search_sequences([F({5}), F({1, 2})], {1: [F()], 2: [F({1})], 5: []})
    assert [c.order for c in res.candidates] == [(1, 2)]
    assert search_sequences([F({5})], {5: []}).candidates == []
    # the target itself is never moved: a pick it blocks is never clear
    assert search_sequences([F({1})], {1: [F({0})]}).candidates == []


def test_a_crowd_beyond_the_beam_is_searched_by_beam_and_says_so():
    # 12 objects each blocking one of the target's grasps... every grasp needs 3 of them
    n = 12
    target = [F({k, (k + 1) % n, (k + 2) % n}) for k in range(n)]
    res = search_sequences(target, {k: [F()] for k in range(n)}, beam_width=8)
    assert not res.exact and res.candidates and len(res.candidates[0].order) == 3
    exact = search_sequences(target, {k: [F()] for k in range(n)}, beam_width=100)
    assert exact.exact and len(exact.candidates[0].order) == 3


def _valid(scene, plan) -> bool:
    """A complete plan whose placements keep to the true footprints and workspace, and whose
    picks and final grasp meet no true object (the independent checks)."""
    ok = plan["status"] in ("ok", "no_interference") and placements_clear(scene, plan)
    return ok and grasp_collisions(scene, plan) == []


def _plan(scene, mode, **kw):
    from ecgrasp.place.objects_table import objects_table_from_scene

    p = plan_placements(
        objects_table_from_scene(scene),
        target=f"id:{scene.target_id}",
        workspace_table_m=scene.workspace_table_m,
        params=PlannerParams(interference=mode, **kw),
    )
    validate_plan(p)
    return p


def test_random_tables_gripper_vs_dt_fewer_moves_never_a_finger_on_an_object():
    moves = {"dt": 0, "gripper": 0}
    valid = {"dt": 0, "gripper": 0}
    for seed in range(12):
        scene = random_layout(5 + seed % 6, rng=seed, random_camera=False)
        for mode in moves:
            plan = _plan(scene, mode)
            ok = _valid(scene, plan)
            valid[mode] += ok
            if ok:
                moves[mode] += len(plan["moves"])
            if mode == "gripper" and plan["status"] in ("ok", "no_interference"):
                # the gripper mode's own plans are never wrong on the truth
                assert ok, (seed, grasp_collisions(scene, plan))
    assert valid["gripper"] >= valid["dt"]
    assert moves["gripper"] <= 0.7 * moves["dt"]


def test_a_neighbour_too_wide_to_grasp_beside_the_target_is_left_where_it_stands():
    # a 14 x 9 cm box 12 cm from the apple, beside it: Dt would have to move it and cannot
    tab = table(
        [(1, "apple", 0.0, 0.0, 0.0, 0.07, 0.07, 0.07), (2, "box", 0.0, 0.12, 0.0, 0.14, 0.09, 0.1)]
    )
    dt = plan_placements(
        tab, target="apple", workspace_table_m=WS, params=PlannerParams(interference="dt")
    )
    assert dt["status"] == "infeasible" and "0.090 m wide" in dt["reason"]
    plan = plan_placements(tab, target="apple", workspace_table_m=WS)
    assert plan["status"] == "no_interference"
    assert plan["interference"]["left_within_dt"][0]["object_id"] == 2
    g = plan["grasp"]["gripper"]
    assert abs(np.sin(g["yaw_rad"])) < 0.3  # the jaws close along x, away from the box


def test_hemmed_in_by_objects_that_cannot_be_grasped_is_infeasible_naming_one():
    # crates (15 cm across at their narrowest, 10 cm tall) 5 mm from the apple on four sides
    books = [(k, "crate", x, y, yaw, 0.21, 0.15, 0.10) for k, (x, y, yaw) in enumerate(
        [(0.12, 0.0, np.pi / 2), (-0.12, 0.0, np.pi / 2), (0.0, 0.12, 0.0), (0.0, -0.12, 0.0)],
        start=2,
    )]  # fmt: skip
    tab = table(
        [(1, "apple", 0.0, 0.0, 0.0, 0.08, 0.08, 0.08), *books], round_=[True] + [False] * 4
    )
    plan = plan_placements(tab, target="apple", workspace_table_m=(-0.6, -0.6, 0.6, 0.6))
    assert plan["status"] == "infeasible"
    assert "(crate) is in the gripper's way to the target at" in plan["reason"]
    assert "cannot itself be grasped: it is 0.150 m across" in plan["reason"]
    # as flat books (3 cm, below the fingertips at 4 cm) they are in nobody's way
    flat = [(*b[:7], 0.03) for b in books]
    tab = table([(1, "apple", 0.0, 0.0, 0.0, 0.08, 0.08, 0.08), *flat], round_=[True] + [False] * 4)
    plan = plan_placements(tab, target="apple", workspace_table_m=(-0.6, -0.6, 0.6, 0.6))
    assert plan["status"] == "no_interference"


def test_the_ring_moves_only_what_blocks_a_grasp_and_says_why():
    scene = named_layout("ring")
    dt, plan = _plan(scene, "dt"), _plan(scene, "gripper")
    assert _valid(scene, dt) and _valid(scene, plan)
    assert 0 < len(plan["moves"]) < len(dt["moves"]) == 7
    moved = {m["object_id"] for m in plan["moves"]}
    for m in plan["moves"]:
        why = m["in_the_way"]
        assert why["rule"] == "gripper" and why["prism"] in ("finger 1", "finger 2", "palm")
        assert why["of_object_id"] == plan["target_id"] or why["of_object_id"] in moved
        assert len(m["pick"]["grasp"]["finger_boxes"]) == 3
    for o in plan["objects"]:
        assert o["interference"] == (o["id"] in moved)
    left = {e["object_id"] for e in plan["interference"]["left_within_dt"]}
    assert left == {o["id"] for o in plan["objects"] if o["within_dt"]} - moved
    assert plan["interference"]["search"] == "exact"


@pytest.mark.parametrize("name", ["experiment1", "experiment2", "experiment3"])
def test_the_papers_experiments_need_no_move_with_the_gripper(name):
    # the cup, the box: within Dt but 2.4 cm or more from the apple's side, out of the fingers'
    # way at the grasp with the most room (docs/method.md, where the two modes differ)
    scene = named_layout(name)
    plan = _plan(scene, "gripper")
    assert plan["status"] == "no_interference" and _valid(scene, plan)
    assert _plan(scene, "dt")["moves"]  # the paper moves them


def test_a_perceived_plan_is_checked_on_the_true_objects_it_matches():
    from ecgrasp.simulate.grasp_check import perceived_placements_clear

    scene = named_layout("experiment3")
    a, b = scene.objects[1], scene.objects[2]
    # the estimates: ids of their own, centres 1 cm off the truth (a perception's errors)
    est = {"id": 17, "center_table_m": [a.center_xy_table_m[0] + 0.01, a.center_xy_table_m[1], 0]}

    def plan_moving_to(xy, oid=17):
        pick = {"center_table_m": est["center_table_m"], "yaw_rad": 0.0}
        place = {"center_table_m": [*xy, 0.0], "yaw_rad": 0.0}
        return {"objects": [est], "moves": [{"object_id": oid, "pick": pick, "place": place}]}

    x0, y0, x1, y1 = scene.workspace_table_m
    free_xy = (x0 + 0.06, y0 + 0.06)  # a free corner of the workspace
    assert all(np.hypot(*np.subtract(o.center_xy_table_m, free_xy)) > 0.15 for o in scene.objects)
    assert perceived_placements_clear(scene, plan_moving_to(free_xy))
    # set down on another true object, or outside the workspace: not clear
    on_b = (b.center_xy_table_m[0] + 0.01, b.center_xy_table_m[1])
    assert not perceived_placements_clear(scene, plan_moving_to(on_b))
    assert not perceived_placements_clear(scene, plan_moving_to((x1 + 0.2, y1)))
    # a moved estimate that matches no true object
    est["center_table_m"] = [x0 - 1.0, y0 - 1.0, 0.0]
    assert not perceived_placements_clear(scene, plan_moving_to(free_xy))


def test_a_grasp_opened_for_a_narrower_target_than_the_true_one_meets_it(monkeypatch):
    # the plan on the true boxes is clear; the same scene with the target estimated 2 cm too
    # narrow (a target seen as a sliver behind another): at the least opening a finger comes
    # down into the true target; opened as wide as the scene allows (the plan's grasp), not
    import dataclasses

    import ecgrasp.place.gripper_mode as gripper_mode

    scene = named_layout("experiment3")
    plan = _plan(scene, "gripper")
    assert plan["status"] == "no_interference" and grasp_collisions(scene, plan) == []
    t = scene.target
    thin = dataclasses.replace(t, size_m=(t.size_m[0] - 0.02, t.size_m[1] - 0.02, t.size_m[2]))
    estimated = dataclasses.replace(
        scene, objects=tuple(thin if o.id == t.id else o for o in scene.objects)
    )
    wide = _plan(estimated, "gripper")
    assert wide["grasp"]["gripper"]["opening_m"] == pytest.approx(0.085)
    assert grasp_collisions(scene, wide) == []
    monkeypatch.setattr(gripper_mode, "opened_wide", lambda grasp, *a, **k: grasp)
    least = _plan(estimated, "gripper")
    assert least["grasp"]["gripper"]["opening_m"] == pytest.approx(0.056 + 0.005)
    lines = grasp_collisions(scene, least)
    assert lines and all("the target itself" in line for line in lines)


def test_a_pick_opened_as_wide_as_pick_and_set_down_allow_keeps_an_off_centre_estimate_clear(
    monkeypatch,
):
    # the bottle the target's grasp needs moved, estimated 4 mm off its true centre along the
    # jaws: at the least opening (its width + 2 x 2.5 mm) a finger comes down into the true
    # bottle; opened as wide as the scene lets the hand come down at the pick and where it
    # sets the bottle down (the plan's pick), neither finger meets it
    import dataclasses
    import math

    import ecgrasp.place.moves as moves

    scene = random_layout(10, rng=5, random_camera=False)
    (move,) = _plan(scene, "gripper")["moves"]
    bottle = next(o for o in scene.objects if o.id == move["object_id"])
    yaw = move["pick"]["grasp"]["yaw_rad"]
    off = dataclasses.replace(
        bottle,
        center_xy_table_m=(
            bottle.center_xy_table_m[0] + 0.004 * math.cos(yaw),
            bottle.center_xy_table_m[1] + 0.004 * math.sin(yaw),
        ),
    )
    estimated = dataclasses.replace(
        scene, objects=tuple(off if o.id == bottle.id else o for o in scene.objects)
    )
    wide = _plan(estimated, "gripper")
    (pick,) = [m["pick"]["grasp"] for m in wide["moves"]]
    least_opening = pick["width_m"] + 2 * 0.0025
    assert least_opening + 0.004 < pick["opening_m"] <= 0.085
    assert wide["moves"][0]["place"]["grasp"]["opening_m"] == pick["opening_m"]
    assert grasp_collisions(scene, wide) == []
    monkeypatch.setattr(moves, "widest_clear_opening", lambda sites, **k: sites[0][0].opening_m)
    least = _plan(estimated, "gripper")
    assert least["moves"][0]["pick"]["grasp"]["opening_m"] == pytest.approx(least_opening)
    lines = grasp_collisions(scene, least)
    assert lines and all("its own object" in line for line in lines)


def test_the_picks_openings_keep_the_clearance_at_the_pick_and_at_the_set_down():
    # the planner's own boxes: each pick's hand, as wide as it was opened, keeps --clearance
    # from every other object where it picks and where it sets down (the scene as it stands
    # at that move); never narrower than the object plus the margins
    from ecgrasp.place.gripper import Boxes, Grasp, in_the_way

    def grasp_of(rec, row):
        palm = next(b for b in rec["finger_boxes"] if b["name"] == "palm")
        return Grasp(
            row, rec["yaw_rad"], rec["width_m"], rec["opening_m"], tuple(palm["center_table_m"]),
            rec["z_tip_table_m"], 0.02, 0.01, 0.05,
        )  # fmt: skip

    widened = 0
    scenes = [random_layout(5 + seed % 6, rng=seed, random_camera=False) for seed in range(12)]
    for scene in [named_layout("ring"), *scenes]:
        plan = _plan(scene, "gripper")
        objs = {o["id"]: o for o in plan["objects"]}
        ids = list(objs)
        xy = np.array([objs[i]["center_table_m"][:2] for i in ids], dtype=np.float64)
        yaw = np.array([objs[i]["yaw_rad"] for i in ids], dtype=np.float64)
        size = np.array([objs[i]["size_m"] for i in ids], dtype=np.float64)
        for m in plan["moves"]:
            row = ids.index(m["object_id"])
            pick = m["pick"]["grasp"]
            assert pick["width_m"] + 0.005 - 1e-9 <= pick["opening_m"] <= 0.085 + 1e-9
            widened += pick["opening_m"] > pick["width_m"] + 0.005 + 1e-9
            boxes = Boxes(xy.copy(), yaw.copy(), size[:, :2] / 2, size[:, 2].copy())
            assert in_the_way(grasp_of(pick, row), boxes, clearance_m=0.01) == []
            xy[row] = m["place"]["center_table_m"][:2]
            yaw[row] = m["place"]["yaw_rad"]
            if pick["opening_m"] > pick["width_m"] + 0.005 + 1e-9:
                boxes = Boxes(xy.copy(), yaw.copy(), size[:, :2] / 2, size[:, 2].copy())
                put = grasp_of(m["place"]["grasp"], row)
                assert in_the_way(put, boxes, clearance_m=0.01) == []
    assert widened >= 2  # (the ring's pick and one on the random tables)


def test_a_set_down_hand_that_meets_a_true_object_is_reported():
    # the ring's plan is clear; its set-down finger moved onto another object is not
    import copy

    scene = named_layout("ring")
    plan = _plan(scene, "gripper")
    assert plan["moves"] and grasp_collisions(scene, plan) == []
    move = plan["moves"][0]
    other = next(o for o in scene.objects if o.id not in (move["object_id"], scene.target_id))
    bad = copy.deepcopy(plan)
    finger = bad["moves"][0]["place"]["grasp"]["finger_boxes"][0]
    finger["center_table_m"] = list(other.center_xy_table_m)
    finger["z_min_m"] = 0.0
    lines = grasp_collisions(scene, bad)
    assert len(lines) == 1 and lines[0].endswith(" mm deep")
    assert lines[0].startswith(
        f"move 1 (set-down of object {move['object_id']}): finger 1 meets the true "
        f"{other.label} (id {other.id}), "
    )
