"""The plan schema ecgrasp.plan/1: every plan the planner makes validates; each error message."""

import copy
import json

import numpy as np
import pytest
from placement_scenes import table

from ecgrasp.place.plan import PlanSchemaError, validate_plan
from ecgrasp.place.planner import PlannerParams, plan_placements


@pytest.fixture(scope="module")
def plan():
    tab = table(
        [(1, "apple", 0.0, 0.0, 0.0, 0.07, 0.07, 0.07), (2, "cup", 0.1, 0.0, 0.0, 0.08, 0.08, 0.1)]
    )
    T = np.eye(4)
    T[2, 3] = 0.7
    p = plan_placements(
        tab,
        target="apple",
        workspace_table_m=(-0.5, -0.5, 0.5, 0.5),
        params=PlannerParams(interference="dt"),  # the cup is 10 cm away: the Dt rule moves it
        T_base_from_table=T,
        source={"log": "a.mcap", "frame_index": 3, "log_time_ns": 99},
    )
    return json.loads(json.dumps(p))  # as a reader of the JSON file sees it


def test_a_plan_has_every_key_of_the_schema(plan):
    validate_plan(plan)
    assert plan["schema"] == "ecgrasp.plan/1" and plan["status"] == "ok"
    assert set(plan) >= {
        "schema",
        "status",
        "source",
        "frames",
        "target_id",
        "objects",
        "moves",
        "grasp",
        "reason",
        "parameters",
        "timings_ms",
    }
    assert plan["source"] == {"log": "a.mcap", "frame_index": 3, "log_time_ns": 99}
    m = plan["moves"][0]
    assert set(m) >= {"step", "object_id", "pick", "place", "field_value", "clearance_m"}
    # added within ecgrasp.plan/1 (issue 17): why it was moved, the grasps at pick and place
    assert m["in_the_way"]["rule"] == "dt" and set(m["pick"]["grasp"]) >= {"yaw_rad", "opening_m"}
    assert plan["interference"]["mode"] == "dt" and plan["grasp"]["gripper"]["finger_boxes"]
    assert m["place"]["center_base_m"][2] == pytest.approx(m["place"]["center_table_m"][2] + 0.7)
    assert set(plan["objects"][0]["ellipse"]) == {"center_m", "semi_axes_m", "yaw_rad"}


def test_extra_keys_are_allowed(plan):
    p = copy.deepcopy(plan)
    p["input"] = {"path": "x"}
    p["moves"][0]["note"] = "extra"
    validate_plan(p)


def _set(path, value):
    def f(p):
        d = p
        for k in path[:-1]:
            d = d[k]
        d[path[-1]] = value

    return f


def _del(path):
    def f(p):
        d = p
        for k in path[:-1]:
            d = d[k]
        del d[path[-1]]

    return f


CASES = [
    (_set(["schema"], "x/1"), "plan.schema must be 'ecgrasp.plan/1'"),
    (_set(["status"], "done"), "plan.status must be one of"),
    (_del(["source"]), "plan.source is missing"),
    (_set(["source", "log"], 3), "plan.source.log must be a string"),
    (_set(["source", "frame_index"], 1.5), "plan.source.frame_index must be an integer"),
    (
        _set(["frames", "T_table_from_camera"], None),
        "plan.frames.T_table_from_camera must be a 4x4",
    ),
    (
        _set(["frames", "T_base_from_table"], [[1, 0]]),
        "plan.frames.T_base_from_table must be a 4x4",
    ),
    (_set(["target_id"], None), "plan.target_id must be an integer"),
    (_set(["target_id"], 42), "plan.target_id 42 is not among plan.objects"),
    (_set(["objects"], {}), "plan.objects must be a list"),
    (_set(["objects", 0, "label"], 1), "plan.objects[0].label must be a string"),
    (_set(["objects", 0, "source"], "magic"), "plan.objects[0].source must be 'detected' or"),
    (_set(["objects", 0, "score"], "high"), "plan.objects[0].score must be a number"),
    (_set(["objects", 0, "size_m"], [1, 2]), "plan.objects[0].size_m must be a list of 3"),
    (_set(["objects", 0, "yaw_rad"], float("nan")), "plan.objects[0].yaw_rad must be finite"),
    (_set(["objects", 0, "interference"], 1), "plan.objects[0].interference must be true or false"),
    (_set(["objects", 0, "ellipse"], []), "plan.objects[0].ellipse must be an object"),
    (_set(["moves"], None), "plan.moves must be a list"),
    (_set(["moves", 0, "step"], 2), "plan.moves[0].step must be 1, got 2"),
    (_set(["moves", 0, "object_id"], 9), "plan.moves[0].object_id 9 is not among plan.objects"),
    (_del(["moves", 0, "pick", "grasp_width_m"]), "plan.moves[0].pick.grasp_width_m is missing"),
    (_set(["moves", 0, "place", "yaw_rad"], None), "plan.moves[0].place.yaw_rad must be a number"),
    (_set(["moves", 0, "clearance_m"], True), "plan.moves[0].clearance_m must be a number"),
    (_set(["grasp"], None), "plan.grasp may only be null when the target is not found"),
    (_set(["grasp", "center_table_m"], [0, 0]), "plan.grasp.center_table_m must be a list of 3"),
    (_set(["reason"], 5), "plan.reason must be a string or null"),
    (_set(["status"], "infeasible"), "plan.reason must say why the status is infeasible"),
    (_set(["moves"], []), "plan.status ok needs at least one move"),
    (_set(["status"], "no_interference"), "plan.status no_interference must have no moves"),
    (_set(["parameters"], []), "plan.parameters must be an object"),
    (_set(["timings_ms"], 3), "plan.timings_ms must be an object"),
    (_set(["timings_ms", "total"], "fast"), "plan.timings_ms.total must be a number"),
]


@pytest.mark.parametrize(("mutate", "message"), CASES, ids=[c[1][:40] for c in CASES])
def test_each_schema_violation_is_named(plan, mutate, message):
    p = copy.deepcopy(plan)
    mutate(p)
    with pytest.raises(PlanSchemaError) as e:
        validate_plan(p)
    assert str(e.value).startswith(message)


def test_target_not_found_plans_validate_with_nulls():
    tab = table([(1, "apple", 0.0, 0.0, 0.0, 0.07, 0.07, 0.07)])
    p = plan_placements(
        tab, target="pear", workspace_table_m=(-1, -1, 1, 1), params=PlannerParams()
    )
    validate_plan(p)
    assert p["target_id"] is None and p["grasp"] is None
    assert p["objects"][0]["distance_to_target_m"] is None
