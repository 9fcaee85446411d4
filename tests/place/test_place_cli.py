"""ecgrasp place / ecgrasp field end to end, on objects artifacts written by the tests."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from ecgrasp.io.artifact import Artifact, ArtifactFrame, read_artifact, write_artifact
from ecgrasp.place.objects_table import objects_table_from_scene
from ecgrasp.place.plan import validate_plan
from ecgrasp.simulate import named_layout
from ecgrasp_cli.app import app

ECGRASP = str(Path(sys.executable).parent / "ecgrasp")
runner = CliRunner()


def _objects_artifact(path: Path, layout="experiment3", *, status="ok", frames=1) -> Path:
    scene = named_layout(layout)
    tab = objects_table_from_scene(scene)
    labels = np.zeros((424, 512), np.int32)
    labels[200:220, 250:270] = 1  # the apple under pixel (260, 210)
    meta = {
        "status": status,
        "reason": None if status == "ok" else "no table plane",
        "T_table_from_camera": np.eye(4).tolist(),
        "T_base_from_table": scene.T_base_from_table.tolist(),
        "workspace_table_m": list(scene.workspace_table_m),
        "source_log": "experiment3.mcap",
    }
    fr = [
        ArtifactFrame(k, 1000 + k, dict(meta), {"objects": tab}, {"labels": labels})
        for k in range(frames)
    ]
    write_artifact(path, Artifact("fit-ellipses", {"tool": "ecgrasp"}, fr), overwrite=True)
    return path


@pytest.fixture(scope="module")
def objects(tmp_path_factory) -> Path:
    return _objects_artifact(tmp_path_factory.mktemp("obj") / "objects.mcap")


def test_place_writes_and_prints_a_valid_plan(objects, tmp_path):
    out = tmp_path / "plan.json"
    r = runner.invoke(
        app,
        [
            "place",
            str(objects),
            "--target",
            "apple",
            "-o",
            str(out),
            "--json",
            "--gripper-max-width",
            "0.1",
            "--interference",
            "dt",
        ],
    )
    assert r.exit_code == 0, r.output
    printed = json.loads(r.stdout)
    written = json.loads(out.read_text())
    validate_plan(written)
    assert printed == written
    assert written["status"] == "ok"
    assert [m["object_id"] for m in written["moves"]] == [2, 3]  # cup, then box
    assert written["source"] == {"log": "experiment3.mcap", "frame_index": 0, "log_time_ns": 1000}
    assert written["parameters"]["gripper_max_width_m"] == 0.1
    assert written["parameters"]["interference"] == "dt"
    assert written["parameters"]["gripper"]["max_opening_m"] == 0.1
    T = named_layout("experiment3").T_base_from_table
    np.testing.assert_allclose(written["frames"]["T_base_from_table"], T)
    for m in written["moves"]:
        np.testing.assert_allclose(
            np.subtract(m["place"]["center_base_m"], m["place"]["center_table_m"]), T[:3, 3]
        )


def test_place_human_output_names_the_moves(objects):
    r = runner.invoke(
        app,
        [
            "place",
            str(objects),
            "-t",
            "pixel:260,210",
            "--gripper-max-width",
            "0.1",
            "--interference",
            "dt",
        ],
    )
    assert r.exit_code == 0, r.output
    assert "move 1: object 2 (cup)" in r.stdout and "move 2: object 3 (box)" in r.stdout
    assert "grasp: object 1 (apple)" in r.stdout


def test_infeasible_exits_3_and_still_writes_the_plan(objects, tmp_path):
    out = tmp_path / "plan.json"
    r = runner.invoke(
        app,
        ["place", str(objects), "--target", "apple", "-o", str(out), "--gripper-max-width", "0.05"],
    )
    assert r.exit_code == 3
    plan = json.loads(out.read_text())
    assert plan["status"] == "infeasible" and "more than the gripper's 0.050 m" in plan["reason"]


def test_target_not_found_exits_3_with_the_plan_on_stdout(objects):
    r = runner.invoke(app, ["place", str(objects), "--target", "banana", "--json"])
    assert r.exit_code == 3
    plan = json.loads(r.stdout)
    validate_plan(plan)
    assert plan["status"] == "target_not_found"


@pytest.mark.parametrize("method", ["rect-apf", "rsc", "circle"])
def test_baseline_methods_run_from_the_cli(objects, method):
    r = runner.invoke(
        app,
        [
            "place",
            str(objects),
            "-t",
            "apple",
            "--method",
            method,
            "--json",
            "--gripper-max-width",
            "0.1",
            "--interference",
            "dt",
            "--seed",
            "3",
        ],
    )
    assert r.exit_code == 0, r.output
    plan = json.loads(r.stdout)
    assert plan["parameters"]["method"] == method and len(plan["moves"]) == 2


def test_free_yaw_and_workspace_options_reach_the_plan(objects):
    r = runner.invoke(
        app,
        [
            "place",
            str(objects),
            "-t",
            "apple",
            "--place-yaw",
            "free",
            "--json",
            "--gripper-max-width",
            "0.1",
            "--interference",
            "dt",
            "--workspace=-0.5,-0.75,0.2,-0.25",
        ],
    )
    assert r.exit_code == 0, r.output
    plan = json.loads(r.stdout)
    assert plan["parameters"]["place_yaw"] == "free"
    assert plan["parameters"]["workspace_table_m"] == [-0.5, -0.75, 0.2, -0.25]


def test_refuses_to_overwrite(objects, tmp_path):
    out = tmp_path / "plan.json"
    out.write_text("{}")
    r = subprocess.run(
        [ECGRASP, "place", str(objects), "-t", "apple", "-o", str(out)],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 1
    assert r.stderr.strip() == f"error: output {out} already exists; pass --overwrite to replace it"
    assert out.read_text() == "{}"


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--workspace", "1,2,3"], "expected XMIN,YMIN,XMAX,YMAX"),
        (["--target", "id:x"], "expected id:N with an integer N"),
        (["--target", "pixel:3"], "expected pixel:U,V with two numbers"),
        (["--method", "magic"], "Invalid value for '--method'"),
    ],
)
def test_usage_errors_exit_2(objects, args, message):
    base = ["place", str(objects)] + ([] if "--target" in args else ["-t", "apple"])
    r = subprocess.run([ECGRASP, *base, *args], capture_output=True, text=True)
    assert r.returncode == 2
    assert message in r.stderr and "Traceback" not in r.stderr


def test_wrong_artifact_stage_is_one_line(tmp_path):
    p = tmp_path / "det.npz"
    write_artifact(p, Artifact("detect", {}, [ArtifactFrame(0, 0)]))
    r = subprocess.run([ECGRASP, "place", str(p), "-t", "apple"], capture_output=True, text=True)
    assert r.returncode == 1
    assert r.stderr.strip() == (
        f"error: {p} is a 'detect' artifact; place takes a log, an objects artifact "
        "(fit-ellipses) or a segment artifact"
    )


def test_failed_frames_and_missing_frames_are_one_line(tmp_path):
    p = _objects_artifact(tmp_path / "failed.npz", status="failed")
    r = subprocess.run([ECGRASP, "place", str(p), "-t", "apple"], capture_output=True, text=True)
    assert r.returncode == 1
    assert r.stderr.strip() == (
        f"error: no frame of {p} has status ok (frame 0: no table plane); "
        "re-run the perception stages"
    )
    q = _objects_artifact(tmp_path / "two.npz", frames=2)
    r = subprocess.run(
        [ECGRASP, "place", str(q), "-t", "apple", "--frame", "5"], capture_output=True, text=True
    )
    assert r.returncode == 1
    assert r.stderr.strip() == f"error: {q} has no frame 5 (frames: 0, 1)"


def test_pixel_outside_the_label_image_is_a_usage_error_naming_its_size(objects, tmp_path):
    out = tmp_path / "p.json"
    r = subprocess.run(
        [ECGRASP, "place", str(objects), "-t", "pixel:900,10", "-o", str(out)],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 2
    line = (
        "Invalid value for '--target': target pixel (900, 10) is outside the 512x424 label "
        "image (u in 0..511, v in 0..423)"
    )
    assert [x for x in r.stderr.splitlines() if "target pixel" in x] == [f"Error: {line}"]
    assert "Traceback" not in r.stderr and not out.exists()


def test_a_pixel_beside_an_object_snaps_to_it_and_says_so(objects, tmp_path):
    # the apple covers columns 250-269 of rows 200-219; (271, 210) is 2 px right of it
    out = tmp_path / "p.json"
    r = subprocess.run(
        [ECGRASP, "place", str(objects), "-t", "pixel:271,210", "-o", str(out)],
        capture_output=True,
        text=True,
    )
    assert r.returncode in (0, 3), r.stderr
    plan = json.loads(out.read_text())
    validate_plan(plan)
    assert plan["target_id"] == 1
    snap = plan["target_snap"]
    assert snap["pixel_px"] == [271, 210] and snap["snapped_px"] == [269, 210]
    assert snap["distance_px"] == 2.0 and snap["radius_px"] == 8.0 and snap["object_id"] == 1
    assert r.stderr.count("warning: target pixel (271, 210) is on no object; took object 1") == 1
    assert "2.0 px away (snap radius 8 px)" in r.stderr
    # further than the radius: not found, no snap
    r = subprocess.run(
        [ECGRASP, "place", str(objects), "-t", "pixel:278,210", "-o", str(out), "--overwrite"],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 3
    plan = json.loads(out.read_text())
    assert plan["status"] == "target_not_found" and "target_snap" not in plan
    assert plan["reason"] == (
        "pixel (278, 210) is on no object (table or background); no object pixel within 8 px"
    )


def test_place_never_imports_torch(objects):
    code = (
        "import sys\n"
        "from typer.testing import CliRunner\n"
        "from ecgrasp_cli.app import app\n"
        f"r = CliRunner().invoke(app, ['place', {str(objects)!r}, '-t', 'apple', '--json',"
        " '--gripper-max-width', '0.1'])\n"
        "assert r.exit_code == 0, r.output\n"
        "print(','.join(m for m in ('torch', 'open3d', 'rerun', 'cv2') if m in sys.modules))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


@pytest.mark.parametrize("suffix", [".npz", ".mcap"])
def test_field_artifact_holds_every_stage(objects, tmp_path, suffix):
    out = tmp_path / f"field{suffix}"
    r = runner.invoke(
        app,
        [
            "field",
            str(objects),
            "-t",
            "apple",
            "-o",
            str(out),
            "--json",
            "--gripper-max-width",
            "0.1",
            "--interference",
            "dt",
            "--resolution",
            "0.01",
        ],
    )
    assert r.exit_code == 0, r.output
    summary = json.loads(r.stdout)
    art = read_artifact(out, expect_stage="field")
    assert [f.meta["plan_stage"] for f in art.frames] == [1, 2]
    assert [f.meta["grasped_id"] for f in art.frames] == [2, 3]
    for fr, st in zip(art.frames, summary["stages"], strict=True):
        g = fr.meta["grid"]
        assert fr.arrays["resultant"].shape == (g["ny"], g["nx"]) == (40, 60)
        ids = fr.tables["fields"]["object_id"].tolist()
        assert sorted(ids) == [1, 2, 3, 4]
        total = sum(fr.arrays[f"field_{i}"] for i in ids)
        np.testing.assert_allclose(fr.arrays["resultant"], total, rtol=1e-5)
        kinds = dict(zip(ids, fr.tables["fields"]["kind"].tolist(), strict=True))
        assert kinds[fr.meta["grasped_id"]] == "attractive"
        assert sum(k == "attractive" for k in kinds.values()) == 1
        np.testing.assert_allclose(
            fr.arrays["x_m"][[0, -1]], [g["x0_m"], g["x0_m"] + (g["nx"] - 1) * g["resolution_m"]]
        )
        # the minimum is a valid cell's neighbourhood: valid mask true near it
        m = fr.meta["minimum"]
        assert m == st["minimum"]
        ix = round((m["center_table_m"][0] - g["x0_m"]) / g["resolution_m"])
        iy = round((m["center_table_m"][1] - g["y0_m"]) / g["resolution_m"])
        assert fr.arrays["valid"][max(iy - 1, 0) : iy + 2, max(ix - 1, 0) : ix + 2].any()
    assert art.provenance["stage"] == "field" and art.provenance["parameters"]["dt_m"] == 0.15


def test_field_exit_3_when_infeasible(objects, tmp_path):
    out = tmp_path / "f.npz"
    r = runner.invoke(
        app, ["field", str(objects), "-t", "apple", "-o", str(out), "--gripper-max-width", "0.05"]
    )
    assert r.exit_code == 3
    art = read_artifact(out)
    assert art.frames[-1].meta["plan_status"] == "infeasible"


def test_field_with_nothing_to_move_writes_one_record_without_grids(tmp_path):
    objects = _objects_artifact(tmp_path / "obj.npz")
    out = tmp_path / "f.mcap"
    # the beverage (id 4) has no object within Dt
    r = runner.invoke(app, ["field", str(objects), "-t", "id:4", "-o", str(out), "--json"])
    assert r.exit_code == 0, r.output
    assert json.loads(r.stdout)["status"] == "no_interference"
    art = read_artifact(out, expect_stage="field")
    assert len(art.frames) == 1
    fr = art.frames[0]
    assert fr.meta["plan_stage"] == 0 and fr.meta["plan_status"] == "no_interference"
    assert fr.arrays == {}


@pytest.mark.parametrize("spelling", ["Apple", "APPLE", " apple "])
def test_class_labels_match_in_any_case(objects, spelling, tmp_path):
    args = ["-t", spelling, "--json", "--gripper-max-width", "0.1", "--interference", "dt"]
    r = runner.invoke(app, ["place", str(objects), *args])
    assert r.exit_code == 0, r.output
    plan = json.loads(r.stdout)
    labels = {o["id"]: o["label"] for o in plan["objects"]}
    assert labels[plan["target_id"]] == "apple"  # the label keeps the detector's spelling
    assert [m["object_id"] for m in plan["moves"]] == [2, 3]
    out = tmp_path / "f.npz"
    r = runner.invoke(app, ["field", str(objects), *args, "-o", str(out), "--resolution", "0.02"])
    assert r.exit_code == 0, r.output
    assert [f.meta["grasped_id"] for f in read_artifact(out).frames] == [2, 3]


def test_an_unknown_label_lists_the_known_ones(objects):
    r = runner.invoke(app, ["place", str(objects), "--target", "Banana", "--json"])
    assert r.exit_code == 3
    plan = json.loads(r.stdout)
    assert plan["status"] == "target_not_found"
    assert plan["reason"] == "no object is labelled 'Banana' (labels: apple, beverage, box, cup)"
