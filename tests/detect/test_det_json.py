"""``ecgrasp detect --json``: per frame every box, and class names in any case.

On the repository's own sample log (no shared data): frame 0 of ``sample_data/experiment3.mcap``
over the full frame at score 0.15 holds two detections, the simulated table top the COCO model
calls a "laptop" (0.20) and a "bench" (0.19); the default ``--exclude`` drops the bench.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from ecgrasp.io.artifact import read_artifact
from ecgrasp_cli.app import app

SAMPLE = Path(__file__).resolve().parents[2] / "sample_data" / "experiment3.mcap"
BASE = ["--frames", "0", "--roi", "full", "--score", "0.15", "--threads", "1", "--json"]
runner = CliRunner()


def _detect(tmp_path: Path, *args: str) -> tuple[dict, dict]:
    out = tmp_path / "det.npz"
    r = runner.invoke(app, ["detect", str(SAMPLE), "-o", str(out), *BASE, *args])
    assert r.exit_code == 0, r.output
    frame = read_artifact(out, expect_stage="detect").frames[0]
    return json.loads(r.stdout), frame.tables["detections"]


def test_json_holds_every_box_as_in_the_artifact(tmp_path):
    summary, table = _detect(tmp_path, "--exclude", "")
    (frame,) = summary["frames"]
    # the keys it had before are all still there
    assert {"index", "log_time_ns", "detections", "labels", "scores", "roi", "reason"} <= set(frame)
    assert frame["detections"] == len(frame["boxes"]) == len(table["label"]) >= 1
    for k, box in enumerate(frame["boxes"]):
        assert set(box) == {"label", "coco_id", "score", "box_xyxy_px"}
        assert box["label"] == table["label"][k] == frame["labels"][k]
        assert box["coco_id"] == int(table["coco_id"][k])
        assert box["score"] == frame["scores"][k]
        assert abs(box["score"] - float(table["score"][k])) <= 5e-5
        np.testing.assert_allclose(box["box_xyxy_px"], table["box_xyxy_px"][k], atol=0.05)
        x0, y0, x1, y1 = box["box_xyxy_px"]
        assert x1 > x0 and y1 > y0
    assert [(b["label"], b["coco_id"]) for b in frame["boxes"]] == [("laptop", 73), ("bench", 15)]


def test_json_boxes_are_empty_without_detections(tmp_path):
    summary, _ = _detect(tmp_path)  # the default --exclude drops the bench
    assert [b["label"] for b in summary["frames"][0]["boxes"]] == ["laptop"]
    summary, _ = _detect(tmp_path, "--exclude", "laptop,bench", "--overwrite")
    assert summary["frames"][0]["detections"] == 0 and summary["frames"][0]["boxes"] == []


@pytest.mark.parametrize("spelling", ["Bench", "BENCH"])
def test_class_names_match_in_any_case(tmp_path, spelling):
    summary, table = _detect(tmp_path, "--classes", spelling, "--exclude", "")
    assert list(table["label"]) == ["bench"]  # stored as the detector spells it
    summary, table = _detect(tmp_path, "--exclude", f"{spelling},Laptop", "--overwrite")
    assert summary["frames"][0]["boxes"] == [] and len(table["label"]) == 0


def test_an_unknown_class_in_any_case_suggests_the_known_one(tmp_path):
    r = runner.invoke(
        app, ["detect", str(SAMPLE), "-o", str(tmp_path / "x.npz"), "--classes", "Cups"]
    )
    assert r.exit_code == 1
    assert "class 'Cups' is not one the detector knows (did you mean cup?)" in str(r.exception)
    assert not (tmp_path / "x.npz").exists()
