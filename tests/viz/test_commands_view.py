"""``ecgrasp view`` and the reusable Rerun options, end to end."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
import shared_data
import viz_scene as sc
from typer.testing import CliRunner
from viz_rrd import Recording

from ecgrasp.io.artifact import write_artifact
from ecgrasp_cli.app import app

ECGRASP = str(Path(sys.executable).parent / "ecgrasp")


def _files(tmp_path):
    det = write_artifact(tmp_path / "det.mcap", sc.detections_artifact())
    obj = write_artifact(tmp_path / "obj.npz", sc.objects_artifact())
    plan = tmp_path / "plan.json"
    plan.write_text(json.dumps(sc.plan_dict()))
    return det, obj, plan


def test_view_json_summary_and_rrd(tmp_path):
    det, obj, plan = _files(tmp_path)
    rrd = tmp_path / "v.rrd"
    res = CliRunner().invoke(
        app, ["view", str(det), str(obj), str(plan), "--rrd", str(rrd), "--json"]
    )
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    assert (out["frames"], out["detections"], out["objects"], out["moves"]) == (2, 4, 4, 1)
    assert out["stages"] == ["detect", "fit-ellipses"] and out["rrd"] == str(rrd)
    assert "world/objects/boxes" in Recording(rrd).entities


def test_view_human_line(tmp_path):
    _, obj, _ = _files(tmp_path)
    r = subprocess.run(
        [ECGRASP, "view", str(obj), "--rrd", str(tmp_path / "h.rrd")],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0, r.stderr
    assert "2 frame(s), world = table frame" in r.stdout and "4 object(s)" in r.stdout


def test_existing_rrd_is_refused_without_overwrite(tmp_path):
    _, obj, _ = _files(tmp_path)
    rrd = tmp_path / "v.rrd"
    rrd.write_bytes(b"x")
    r = subprocess.run(
        [ECGRASP, "view", str(obj), "--rrd", str(rrd)], capture_output=True, text=True
    )
    assert r.returncode == 1
    assert r.stderr.strip() == f"error: output {rrd} already exists; pass --overwrite to replace it"
    assert rrd.read_bytes() == b"x"
    r = subprocess.run(
        [ECGRASP, "view", str(obj), "--rrd", str(rrd), "--overwrite"],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0 and rrd.stat().st_size > 1000


def test_rrd_suffix_is_checked(tmp_path):
    _, obj, _ = _files(tmp_path)
    r = subprocess.run(
        [ECGRASP, "view", str(obj), "--rrd", str(tmp_path / "v.mcap")],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 1
    assert (
        "a Rerun recording file name must end in .rrd" in r.stderr and "Traceback" not in r.stderr
    )


def test_bad_viewer_url(tmp_path):
    _, obj, _ = _files(tmp_path)
    r = subprocess.run(
        [ECGRASP, "view", str(obj), "--rerun-url", "localhost:9876"], capture_output=True, text=True
    )
    assert r.returncode == 1 and "is not a Rerun viewer url" in r.stderr


def test_missing_artifact_is_one_line(tmp_path):
    r = subprocess.run(
        [ECGRASP, "view", str(tmp_path / "nope.mcap"), "--rrd", str(tmp_path / "a.rrd")],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 1
    assert r.stderr.count("\n") == 1
    assert r.stderr.startswith(f"error: artifact {tmp_path / 'nope.mcap'} does not exist; pass ")
    assert not (tmp_path / "a.rrd").exists()


def test_no_input_is_a_usage_error(tmp_path):
    r = subprocess.run(
        [ECGRASP, "view", "--rrd", str(tmp_path / "a.rrd")], capture_output=True, text=True
    )
    assert r.returncode == 2 and "give at least one artifact or plan, or --log LOG" in r.stderr


@pytest.mark.realdata
def test_view_of_a_real_log_alone(tmp_path):
    log = shared_data.ROS1_BAG
    res = CliRunner().invoke(
        app, ["view", "--log", str(log), "--rrd", str(tmp_path / "l.rrd"), "--json"]
    )
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    assert out["frames"] == 9 and out["images"] == 9 and out["world_frame"] == "camera"


def test_emit_to_rerun_does_nothing_unless_asked(tmp_path):
    from ecgrasp_cli.rerun_options import emit_to_rerun

    assert emit_to_rerun(artifacts=[sc.objects_artifact(1)]) is None
    out = emit_to_rerun(
        rrd=tmp_path / "e.rrd", artifacts=[sc.objects_artifact(1)], plan=sc.plan_dict()
    )
    assert out is not None and out["objects"] == 2 and out["moves"] == 1
    assert (tmp_path / "e.rrd").exists()


def test_check_rerun_options_before_the_work(tmp_path):
    from ecgrasp.errors import ArtifactError, ConfigError
    from ecgrasp_cli.rerun_options import check_rerun_options

    (tmp_path / "x.rrd").write_bytes(b"")
    with pytest.raises(ArtifactError, match="already exists"):
        check_rerun_options(rrd=tmp_path / "x.rrd")
    with pytest.raises(ConfigError, match="not a Rerun viewer url"):
        check_rerun_options(rerun_url="http://x")
    check_rerun_options(rrd=tmp_path / "x.rrd", overwrite=True)


def test_view_help_has_an_example():
    r = subprocess.run([ECGRASP, "view", "--help"], capture_output=True, text=True)
    assert r.returncode == 0 and "Example: ecgrasp view" in r.stdout
