"""``ecgrasp place LOG``: the whole pipeline in one process, equal to the stages run one by one."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from ecgrasp.config import load_config
from ecgrasp.errors import LogReadError
from ecgrasp.place.plan import validate_plan
from ecgrasp.stages.pipeline import TargetMissingError, run_pipeline
from ecgrasp_cli.app import app

ECGRASP = str(Path(sys.executable).parent / "ecgrasp")
SAMPLE = Path(__file__).resolve().parents[2] / "sample_data" / "experiment3.mcap"
VOLATILE = ("timings_ms", "input", "pipeline", "made_from")


PAPER = ["--interference", "dt"]  # the paper's rule: every object within Dt is moved


def _stable(plan: dict) -> dict:
    return {k: v for k, v in plan.items() if k not in VOLATILE}


def test_sample_log_plan_moves_cup_then_box_and_frees_the_apple(tmp_path):
    from ecgrasp.simulate import read_ground_truth

    out = tmp_path / "plan.json"
    r = subprocess.run(
        [ECGRASP, "place", str(SAMPLE), "-o", str(out), "--interference", "dt"],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0, r.stderr
    assert "in the way (within Dt = 0.150 m): object" in r.stdout and "grasp: object" in r.stdout
    plan = json.loads(out.read_text())
    validate_plan(plan)
    assert plan["status"] == "ok"
    assert plan["pipeline"]["fused"] and plan["pipeline"]["frames"] == [0, 1, 2]
    assert plan["pipeline"]["target_source"].startswith("log metadata")
    truth = read_ground_truth(SAMPLE).scene
    true_xy = {o.label: np.array(o.center_xy_table_m) for o in truth.objects}
    by_id = {o["id"]: o for o in plan["objects"]}

    def nearest_label(xy):
        return min(true_xy, key=lambda lab: np.linalg.norm(true_xy[lab] - xy))

    assert nearest_label(by_id[plan["target_id"]]["center_table_m"][:2]) == "apple"
    moved = [nearest_label(by_id[m["object_id"]]["center_table_m"][:2]) for m in plan["moves"]]
    assert moved == ["cup", "box"]  # both within Dt, in distance order
    target_xy = np.array(by_id[plan["target_id"]]["center_table_m"][:2])
    for m in plan["moves"]:
        place_xy = np.array(m["place"]["center_table_m"][:2])
        assert np.linalg.norm(place_xy - target_xy) >= plan["parameters"]["dt_m"] - 1e-9
        assert m["clearance_m"] >= plan["parameters"]["clearance_m"] - 1e-9
    # the default workspace: the board shrunk by 1 cm, a polygon inside the recorded box
    poly = np.asarray(plan["parameters"]["workspace_polygon_table_m"])
    x0, y0, x1, y1 = plan["parameters"]["workspace_table_m"]
    assert poly.shape[1] == 2 and len(poly) >= 3
    np.testing.assert_allclose([*poly.min(axis=0), *poly.max(axis=0)], [x0, y0, x1, y1])


def test_by_default_the_gripper_reaches_the_apple_between_the_cup_and_the_box(tmp_path):
    from ecgrasp.simulate import read_ground_truth
    from ecgrasp.simulate.grasp_check import grasp_collisions

    out = tmp_path / "plan.json"
    r = subprocess.run(
        [ECGRASP, "place", str(SAMPLE), "-o", str(out)], capture_output=True, text=True
    )
    assert r.returncode == 0, r.stderr
    assert "in the way (of the gripper's fingers): nothing" in r.stdout
    assert r.stdout.count("not in the gripper's way") == 2
    plan = json.loads(out.read_text())
    validate_plan(plan)
    # the cup and the box stand within Dt (10 and 14 cm) but out of the fingers' way
    assert plan["status"] == "no_interference" and plan["moves"] == []
    assert plan["interference"]["mode"] == "gripper"
    left = plan["interference"]["left_within_dt"]
    assert len(left) == 2 and all(e["why"] == "not in the gripper's way" for e in left)
    truth = read_ground_truth(SAMPLE).scene
    assert grasp_collisions(truth, plan) == []  # checked on the true footprints


def test_an_explicit_workspace_is_the_rectangle_alone(tmp_path):
    out = tmp_path / "plan.json"
    ws = [-0.5, -0.7, 0.3, -0.2]
    r = subprocess.run(
        [
            ECGRASP,
            "place",
            str(SAMPLE),
            "-o",
            str(out),
            "--workspace",
            ",".join(map(str, ws)),
            "--interference",
            "dt",
        ],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0, r.stderr
    plan = json.loads(out.read_text())
    assert plan["status"] == "ok" and len(plan["moves"]) == 2
    assert plan["parameters"]["workspace_polygon_table_m"] is None
    assert plan["parameters"]["workspace_table_m"] == pytest.approx(ws)
    for m in plan["moves"]:
        x, y = m["place"]["center_table_m"][:2]
        assert ws[0] < x < ws[2] and ws[1] < y < ws[3]


def test_in_one_process_equals_stage_by_stage(tmp_path):
    cfg = load_config().with_overrides("place", interference="dt")  # two moves, two stages
    res = run_pipeline(SAMPLE, config=cfg, target=None, save_stages=tmp_path / "st")
    names = sorted(p.name for p in (tmp_path / "st").iterdir())
    assert names == ["detections.mcap", "field.mcap", "objects.mcap", "segment.mcap"]
    target = res.plan["pipeline"]["target"]
    out = tmp_path / "again.json"
    r = CliRunner().invoke(
        app,
        ["place", str(tmp_path / "st" / "objects.mcap"), "-t", target, "-o", str(out), *PAPER],
    )
    assert r.exit_code == 0, r.output
    assert _stable(json.loads(out.read_text())) == _stable(json.loads(json.dumps(res.plan)))
    # from the segment artifact too (fit-ellipses runs on the way)
    out2 = tmp_path / "from_segment.json"
    r = CliRunner().invoke(
        app,
        ["place", str(tmp_path / "st" / "segment.mcap"), "-t", target, "-o", str(out2), *PAPER],
    )
    assert r.exit_code == 0, r.output
    assert _stable(json.loads(out2.read_text())) == _stable(json.loads(json.dumps(res.plan)))


def test_fusing_frames_lowers_the_depth_noise_on_the_table():
    cfg = load_config()
    one = run_pipeline(SAMPLE, config=cfg, frame=0, detect=False, target="id:1")
    fused = run_pipeline(SAMPLE, config=cfg, detect=False, target="id:1")
    seg1 = one.artifacts["segment"].frames[0].meta
    seg3 = fused.artifacts["segment"].frames[0].meta
    assert seg3["plane_rms_m"] < seg1["plane_rms_m"]
    assert one.plan["pipeline"]["frames"] == [0] and fused.plan["pipeline"]["frames"] == [0, 1, 2]


def test_no_target_anywhere_is_a_usage_error_listing_the_objects(tmp_path, depth_log, table_depth):
    log = depth_log(tmp_path / "table.mcap", [table_depth] * 2)
    with pytest.raises(TargetMissingError, match=r"no target given: pass --target"):
        run_pipeline(log, config=load_config(), detect=False)
    r = subprocess.run(
        [ECGRASP, "place", str(log), "--no-detect", "-o", str(tmp_path / "p.json")],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 2
    assert "no target given: pass --target LABEL, id:N or pixel:U,V (objects found: none)" in (
        r.stderr
    )
    assert "Traceback" not in r.stderr
    assert not (tmp_path / "p.json").exists()


def test_target_from_the_configuration_file(tmp_path):
    cfg_file = tmp_path / "c.toml"
    cfg_file.write_text("[pipeline]\ntarget = 'id:1'\nfuse = 1\n")
    out = tmp_path / "p.json"
    r = CliRunner().invoke(
        app, ["place", str(SAMPLE), "--no-detect", "--config", str(cfg_file), "-o", str(out)]
    )
    assert r.exit_code in (0, 3), r.output
    plan = json.loads(out.read_text())
    assert plan["target_id"] == 1
    assert plan["pipeline"]["target_source"] == "configuration"
    assert plan["pipeline"]["frames"] == [0]
    assert plan["pipeline"]["configuration"]["pipeline"]["fuse"]["source"] == f"file {cfg_file}"


@pytest.mark.parametrize(
    ("depth", "message"),
    [
        ("nan", "no frame of"),
        ("wall", None),
    ],
)
def test_degenerate_frames_give_a_clear_status(tmp_path, depth, message, depth_log):
    if depth == "nan":
        frames = [np.full((424, 512), np.nan, np.float32)] * 2
    else:  # a camera looking straight at a wall 1 m away: one plane, nothing on it
        frames = [np.full((424, 512), 1.0, np.float32)] * 2
    log = depth_log(tmp_path / f"{depth}.mcap", frames)
    r = subprocess.run(
        [ECGRASP, "place", str(log), "--no-detect", "-t", "id:1", "-o", str(tmp_path / "p.json")],
        capture_output=True,
        text=True,
    )
    assert "Traceback" not in r.stderr
    if message is not None:
        assert r.returncode == 1
        assert message in r.stderr
        assert not (tmp_path / "p.json").exists()
    else:
        assert r.returncode == 3
        plan = json.loads((tmp_path / "p.json").read_text())
        validate_plan(plan)
        assert plan["status"] == "target_not_found"


def test_only_the_table_means_target_not_found(tmp_path, depth_log, table_depth):
    log = depth_log(tmp_path / "table.mcap", [table_depth] * 3)
    res = run_pipeline(log, config=load_config(), detect=False, target="id:1")
    assert res.plan["status"] == "target_not_found"
    assert res.plan["objects"] == []


def test_all_nan_depth_raises_a_log_read_error(tmp_path, depth_log):
    log = depth_log(tmp_path / "nan.mcap", [np.full((424, 512), np.nan, np.float32)])
    with pytest.raises(LogReadError, match="has depth readings on 20% of its pixels"):
        run_pipeline(log, config=load_config(), detect=False, target="id:1")


def test_a_label_the_detector_misses_is_found_by_the_logs_recorded_position(tmp_path):
    res = run_pipeline(SAMPLE, config=load_config(), target="apple", detect=False)
    assert res.plan["status"] == "no_interference"  # the gripper reaches the apple as it stands
    assert res.plan["pipeline"]["target"].startswith("id:")
    assert "target_center_base_m" in res.plan["pipeline"]["target_source"]
    # a label that is not the log's target stays as given
    other = run_pipeline(SAMPLE, config=load_config(), target="cup", detect=False)
    assert other.plan["status"] == "target_not_found"


def test_a_saved_objects_artifact_keeps_the_logs_target(tmp_path):
    res = run_pipeline(SAMPLE, config=load_config(), detect=False, save_stages=tmp_path / "st")
    out = tmp_path / "again.json"
    r = CliRunner().invoke(app, ["place", str(tmp_path / "st" / "objects.mcap"), "-o", str(out)])
    assert r.exit_code == 0, r.output
    assert json.loads(out.read_text())["target_id"] == res.plan["target_id"]


# --fuse K beyond the log's valid frames ----------------------------------------------------

FUSE_SHARE = "(depth on 20% of the pixels or more)"


def test_an_explicit_fuse_beyond_the_valid_frames_warns(tmp_path):
    out = tmp_path / "p.json"
    args = ["place", str(SAMPLE), "--no-detect", "-t", "id:1", "--fuse", "5", "-o", str(out)]
    r = CliRunner().invoke(app, args)
    assert r.exit_code == 0, r.output
    line = f"--fuse 5: the log has only 3 valid frames {FUSE_SHARE}; fused 3"
    assert f"warning: {line}\n" in r.stderr
    plan = json.loads(out.read_text())
    assert plan["pipeline"]["frames"] == [0, 1, 2]
    assert line in plan["pipeline"]["warnings"]


def test_a_configured_fuse_beyond_the_valid_frames_warns_naming_the_file(tmp_path):
    cfg_file = tmp_path / "c.toml"
    cfg_file.write_text("[pipeline]\nfuse = 4\n")
    res = run_pipeline(SAMPLE, config=load_config(cfg_file), detect=False, target="id:1")
    assert res.plan["pipeline"]["warnings"] == [
        f"pipeline.fuse = 4 (file {cfg_file}): the log has only 3 valid frames {FUSE_SHARE}; "
        "fused 3"
    ]


def test_the_default_fuse_takes_the_frames_a_short_log_has_quietly():
    res = run_pipeline(SAMPLE, config=load_config(), detect=False, target="id:1")
    assert load_config().get("pipeline", "fuse") == 5
    assert res.plan["pipeline"]["frames"] == [0, 1, 2]
    assert not any("fuse" in w for w in res.plan["pipeline"]["warnings"])
    # a log with as many valid frames as asked for: no warning either
    cfg = load_config().with_overrides("pipeline", fuse=3)
    res = run_pipeline(SAMPLE, config=cfg, detect=False, target="id:1")
    assert not any("fuse" in w for w in res.plan["pipeline"]["warnings"])


def test_one_valid_frame_for_an_explicit_fuse_is_planned_alone(tmp_path, depth_log, table_depth):
    nan = np.full_like(table_depth, np.nan)
    log = depth_log(tmp_path / "one.mcap", [nan, table_depth, nan])
    cfg = load_config().with_overrides("pipeline", fuse=3)
    res = run_pipeline(log, config=cfg, detect=False, target="id:1")
    assert res.plan["pipeline"]["frames"] == [1] and not res.plan["pipeline"]["fused"]
    assert res.plan["pipeline"]["warnings"] == [
        f"--fuse 3: the log has only 1 valid frame {FUSE_SHARE}; planned on it alone"
    ]


# class labels in any case --------------------------------------------------------------------


def test_the_logs_target_label_matches_in_any_case():
    res = run_pipeline(SAMPLE, config=load_config(), target="APPLE", detect=False)
    same = run_pipeline(SAMPLE, config=load_config(), target="apple", detect=False)
    assert res.plan["status"] == "no_interference"
    assert res.plan["pipeline"]["target"] == same.plan["pipeline"]["target"]
    assert res.plan["target_id"] == same.plan["target_id"]


def _objects_record(labels: list[str]):
    from ecgrasp.io.artifact import ArtifactFrame

    n = len(labels)
    table = {
        "id": np.arange(1, n + 1, dtype=np.int32),
        "label": np.array(labels, dtype=str),
        "center_table_m": np.zeros((n, 3)),
    }
    return ArtifactFrame(0, 0, {"T_base_from_table": np.eye(4).tolist()}, {"objects": table})


def test_resolve_target_compares_labels_in_any_case():
    from ecgrasp.stages.pipeline import SCENE_METADATA, resolve_target

    rec = _objects_record(["cup", "apple"])
    meta = {SCENE_METADATA: {"target": "Apple"}}
    got = resolve_target(rec, cli_target=None, config_target=None, metadata=meta)
    assert got == ("Apple", f"log metadata ({SCENE_METADATA}.target)")
    got = resolve_target(rec, cli_target=None, config_target="CUP", metadata=meta)
    assert got == ("CUP", "configuration")
    # the log's own target named in another case, which no object carries: its position
    rec = _objects_record(["unknown", "unknown"])
    meta = {SCENE_METADATA: {"target": "apple", "target_center_base_m": "[0.0, 0.0, 0.0]"}}
    spec, source = resolve_target(rec, cli_target="Apple", config_target=None, metadata=meta)
    assert spec == "id:1" and "target_center_base_m" in source


# --config - with a batch ---------------------------------------------------------------------


def test_a_batch_reads_a_configuration_on_stdin_once_for_every_worker(tmp_path):
    logs = tmp_path / "logs"
    logs.mkdir()
    for name in ("a.mcap", "b.mcap"):
        (logs / name).write_bytes(SAMPLE.read_bytes())
    plans = tmp_path / "plans"
    cmd = [ECGRASP, "place", str(logs), "-o", str(plans), "--no-detect", "--jobs", "2"]
    r = subprocess.run(
        [*cmd, "--config", "-", "--json"],
        input="[place]\ndt_m = 0.2\n",
        capture_output=True,
        text=True,
    )
    assert r.returncode in (0, 3), r.stderr
    for name in ("a", "b"):
        plan = json.loads((plans / f"{name}.plan.json").read_text())
        # both workers planned with the piped value, not the default 0.15
        assert plan["made_from"]["parameters"]["configuration"]["place"]["dt_m"] == 0.2
    # the same configuration through a process substitution reuses both plans
    r2 = subprocess.run(
        [
            "bash",
            "-c",
            " ".join([*cmd, "--json", "--config", "<(printf '[place]\\ndt_m = 0.2\\n')"]),
        ],
        capture_output=True,
        text=True,
    )
    assert r2.returncode == 0, r2.stderr
    statuses = [json.loads(line)["status"] for line in r2.stdout.splitlines() if line.strip()]
    assert statuses == ["skipped", "skipped"]


def test_a_pixel_outside_the_logs_images_is_a_usage_error_before_any_frame_is_read(
    tmp_path, depth_log, table_depth, monkeypatch
):
    from ecgrasp.stages import pipeline
    from ecgrasp.stages.pipeline import TargetPixelError

    log = depth_log(tmp_path / "table.mcap", [table_depth] * 2)
    r = subprocess.run(
        [
            ECGRASP,
            "place",
            str(log),
            "--no-detect",
            "-t",
            "pixel:512,10",
            "-o",
            str(tmp_path / "p"),
        ],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 2
    assert [x for x in r.stderr.splitlines() if "target pixel" in x] == [
        "Error: Invalid value for '--target': target pixel (512, 10) is outside the 512x424 "
        "label image (u in 0..511, v in 0..423)"
    ]
    assert not (tmp_path / "p").exists()

    def no_frames(*args, **kwargs):
        raise AssertionError("frames read before the target pixel was checked")

    monkeypatch.setattr(pipeline, "select_frames", no_frames)
    with pytest.raises(TargetPixelError, match=r"\(3, 424\) is outside the 512x424"):
        run_pipeline(log, config=load_config(), detect=False, target="pixel:3,424")


def test_a_pixel_beside_an_object_of_the_log_snaps_to_it_and_warns(tmp_path):
    first = run_pipeline(SAMPLE, config=load_config(), detect=False, target="id:1", frame=0)
    labels = first.artifacts["fit-ellipses"].frames[0].arrays["labels"]
    ids = set(first.artifacts["fit-ellipses"].frames[0].tables["objects"]["id"].tolist())
    # 2 px right of the object's rightmost pixel in its middle row, on nothing, with no other
    # object pixel as near
    vs, us = np.nonzero(labels == 1)
    v = int(np.median(vs))
    u = int(us[vs == v].max()) + 2
    near = labels[v - 2 : v + 3, u - 2 : u + 3]
    assert labels[v, u] == 0 and set(near[near > 0].tolist()) == {1} and 1 in ids
    out = tmp_path / "p.json"
    args = ["place", str(SAMPLE), "--no-detect", "--frame", "0", "-t", f"pixel:{u},{v}"]
    r = subprocess.run(
        [ECGRASP, *args, "-o", str(out)],
        capture_output=True,
        text=True,
    )
    assert r.returncode in (0, 3), r.stderr
    plan = json.loads(out.read_text())
    validate_plan(plan)
    assert plan["target_id"] == 1
    snap = plan["target_snap"]
    nearest = float(np.hypot(us - u, vs - v).min())  # 1.4 or 2 px
    assert snap["object_id"] == 1 and snap["pixel_px"] == [u, v]
    assert snap["distance_px"] == pytest.approx(nearest, abs=1e-3) and nearest <= 2.0
    assert snap["warning"] in plan["pipeline"]["warnings"]
    assert r.stderr.count(f"warning: target pixel ({u}, {v}) is on no object; took object 1") == 1


def _hidden_behind_a_cereal_box(tmp_path, label):
    """The plan for a ``label`` object behind a cereal box, seen only as a 2 cm sliver at the
    box's side."""
    from ecgrasp.simulate import layouts
    from ecgrasp.simulate.recorder import record_scene

    objs = [layouts._obj(1, label, (-0.26, -0.62)), layouts._obj(2, "cereal_box", (-0.15, -0.50))]
    log = tmp_path / f"hidden-{label}.mcap"
    record_scene(layouts._scene(f"hidden-{label}", objs, target_id=1), log, frames=1, seed=0)
    return run_pipeline(log, config=load_config(), detect=False, target="id:2").plan


def test_a_target_hidden_in_part_behind_a_nearer_object_is_warned_of(tmp_path):
    # a can behind a cereal box: its footprint is the part seen, and the plan says so; the
    # sample log's target is in the open
    plan = _hidden_behind_a_cereal_box(tmp_path, "can")
    by_id = {o["id"]: o for o in plan["objects"]}
    assert min(by_id[2]["size_m"][:2]) < 0.03  # the sliver
    share = plan["pipeline"]["target_hidden_outline_share"]
    assert share >= 0.3
    (w,) = [w for w in plan["pipeline"]["warnings"] if "hidden in part" in w]
    assert w.startswith("the target, object 2, is hidden in part")
    cfg = load_config()
    for k in (1, 2, 3, 4):  # every object of the sample log, each in the open
        sample = run_pipeline(SAMPLE, config=cfg, detect=False, target=f"id:{k}").plan
        assert sample["pipeline"]["target_hidden_outline_share"] < 0.3
        assert not any("hidden in part" in w for w in sample["pipeline"]["warnings"])


def test_a_ball_hidden_in_part_is_the_whole_ball_and_no_warning(tmp_path):
    # an 80 mm apple in the can's place: the strip seen is the ball the view explains
    # (fit/hidden_ball.py), fitted whole, so nothing of it is left to warn of
    plan = _hidden_behind_a_cereal_box(tmp_path, "apple")
    apple = {o["id"]: o for o in plan["objects"]}[2]
    assert apple["size_m"][0] == pytest.approx(0.080, abs=0.003)
    assert apple["size_m"][0] == apple["size_m"][1]
    assert plan["pipeline"]["target_hidden_outline_share"] >= 0.3
    assert not any("hidden in part" in w for w in plan["pipeline"]["warnings"])
