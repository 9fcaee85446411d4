"""One scene per plan: ``place`` fuses only frames of the reference frame's scene, ``info``
lists a log's scenes, and one frame gives one result wherever it sits in a log."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import shared_data
from typer.testing import CliRunner

from ecgrasp.config import load_config
from ecgrasp.detect.detector import Detections
from ecgrasp.io.log_info import log_scenes
from ecgrasp.io.log_reader import open_log
from ecgrasp.segment.params import SegmentParams
from ecgrasp.stages.detect import detect_frame
from ecgrasp.stages.pipeline import run_pipeline
from ecgrasp.stages.segment import segment_log_frame
from ecgrasp_cli.app import app

SAMPLE = Path(__file__).resolve().parents[2] / "sample_data" / "experiment3.mcap"


def _depths(path: Path) -> list[np.ndarray]:
    with open_log(path) as log:
        return [fr.depth_m for fr in log.frames()]


@pytest.fixture
def two_scene_log(simulated_logs, tmp_path, depth_log):
    """Frames 0-1: simulated scene 0 (two noisy frames); frames 2-3: scene 1, same camera."""
    a, b = _depths(simulated_logs[0]), _depths(simulated_logs[1])
    return depth_log(tmp_path / "two_scenes.mcap", [*a, *b])


def test_a_log_whose_scene_changes_fuses_only_the_first_scene_and_warns(two_scene_log):
    cfg = load_config().with_overrides("pipeline", fuse=5)
    res = run_pipeline(two_scene_log, config=cfg, detect=False, target="id:1")
    pipe = res.plan["pipeline"]
    assert pipe["frames"] == [0, 1] and pipe["fused"]
    change = [w for w in pipe["warnings"] if w.startswith("the scene changes at frame 2:")]
    assert len(change) == 1, pipe["warnings"]
    assert "fused frames 0, 1 only" in change[0]
    assert not any("--fuse" in w for w in pipe["warnings"])  # not "the log has only 2 frames"


def test_the_scene_change_is_printed_on_stderr(two_scene_log, tmp_path):
    out = tmp_path / "p.json"
    r = CliRunner().invoke(
        app, ["place", str(two_scene_log), "--no-detect", "-t", "id:1", "-o", str(out)]
    )
    assert r.exit_code in (0, 3), r.output
    assert "warning: the scene changes at frame 2: " in r.stderr
    assert json.loads(out.read_text())["pipeline"]["frames"] == [0, 1]


def test_frame_n_plans_on_frame_n_alone_without_a_scene_warning(two_scene_log):
    res = run_pipeline(two_scene_log, config=load_config(), frame=3, detect=False, target="id:1")
    assert res.plan["pipeline"]["frames"] == [3] and not res.plan["pipeline"]["fused"]
    assert not any("scene" in w for w in res.plan["pipeline"]["warnings"])


def test_a_static_noisy_log_is_one_scene_and_fused_whole():
    res = run_pipeline(SAMPLE, config=load_config(), detect=False, target="id:1")
    assert res.plan["pipeline"]["frames"] == [0, 1, 2]
    assert not any("scene" in w for w in res.plan["pipeline"]["warnings"])
    with open_log(SAMPLE) as log:
        assert log_scenes(log) == [(0, 2)]


def test_info_lists_the_scenes_in_json_and_text(two_scene_log):
    r = CliRunner().invoke(app, ["info", str(two_scene_log), "--json"])
    assert r.exit_code == 0, r.output
    assert json.loads(r.stdout)["scenes"] == [
        {"first_frame": 0, "last_frame": 1, "frames": 2},
        {"first_frame": 2, "last_frame": 3, "frames": 2},
    ]
    r = CliRunner().invoke(app, ["info", str(two_scene_log)])
    assert r.exit_code == 0, r.output
    assert "  scenes      2: frames 0-1, 2-3\n" in r.stdout


# -- deterministic on content -------------------------------------------------------------


@pytest.fixture
def repeated_frame_log(simulated_logs, tmp_path, depth_log):
    """Frames 0 and 3 are the same image (scene 2's first frame); 1 and 2 other scenes."""
    same = _depths(simulated_logs[2])[0]
    others = [_depths(simulated_logs[3])[0], _depths(simulated_logs[4])[0]]
    return depth_log(tmp_path / "repeat.mcap", [same, *others, same])


def test_the_same_frame_segments_alike_at_index_0_and_3(repeated_frame_log):
    with open_log(repeated_frame_log) as log:
        frames = {fr.index: fr for fr in log.frames(indices=[0, 3])}
    recs = {
        k: segment_log_frame(fr, None, params=SegmentParams(), seed=7)[0]
        for k, fr in frames.items()
    }
    a, b = recs[0], recs[3]
    assert a.meta["plane_camera"] == b.meta["plane_camera"]
    assert a.tables.keys() == b.tables.keys()
    for name in a.tables:
        for col in a.tables[name]:
            np.testing.assert_array_equal(a.tables[name][col], b.tables[name][col])
    for name in a.arrays:
        np.testing.assert_array_equal(a.arrays[name], b.arrays[name])
    # and the seed still matters: another --seed draws other RANSAC samples
    c = segment_log_frame(frames[0], None, params=SegmentParams(), seed=8)[0]
    assert c.meta["plane_camera"] != a.meta["plane_camera"]


class _RecordingDetector:
    """Stands in for the SSD: records the crop it is given, finds nothing."""

    def __init__(self):
        self.crops = []

    def detect(self, image_rgb, *, crop_xyxy_px=None, **kw):
        self.crops.append(crop_xyxy_px)
        return Detections.empty()


def test_the_same_frame_gets_the_same_table_roi_at_index_0_and_3(repeated_frame_log):
    det = _RecordingDetector()
    with open_log(repeated_frame_log) as log:
        metas = [detect_frame(det, fr, roi="table", seed=3)[0].meta for fr in log.frames()]
    assert metas[0]["roi"] == "table", metas[0]["reason"]
    assert metas[0]["crops_xyxy_px"] == metas[3]["crops_xyxy_px"]
    assert det.crops[0] == det.crops[3] and det.crops[0] is not None


# -- the real log: nine tables, one a second ----------------------------------------------


@pytest.mark.realdata
def test_the_real_uois_log_has_nine_scenes_and_plans_on_the_first_alone():
    with open_log(shared_data.ROS2_LOG) as log:
        assert log_scenes(log) == [(k, k) for k in range(9)]
    res = run_pipeline(shared_data.ROS2_LOG, config=load_config(), detect=False, target="id:1")
    assert res.plan["pipeline"]["frames"] == [0] and not res.plan["pipeline"]["fused"]
    assert any(
        w.startswith("the scene changes at frame 1:") for w in res.plan["pipeline"]["warnings"]
    )
