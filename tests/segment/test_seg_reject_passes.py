"""The reject passes of the size filter: one interface, the list from the configuration, each
timed by its name, every cluster they drop kept with its reason and rule."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ecgrasp.segment import segmenter
from ecgrasp.segment.params import SegmentParams
from ecgrasp.segment.passes.reject import Clusters
from ecgrasp.segment.segmenter import reject_passes, segment_frame
from ecgrasp.stages.segment import result_to_frame
from tests.segment.synth_scene import KINECT_SD, Thing, camera_pose, render_depth

ALL = [
    "reject_short",
    "reject_noise",
    "reject_small",
    "reject_low",
    "reject_smear",
    "reject_table_edge",
]
OBJECT = Thing("box", (0.0, 0.0), (0.08, 0.06, 0.05))
SPECK = Thing("box", (0.12, 0.05), (0.01, 0.01, 0.012))  # ~1.3 cm^2 seen: no object
PLATE = Thing("box", (0.15, 0.05), (0.08, 0.08, 0.008))  # every point under 1 cm
CLOSE = {"height_m": 0.5, "back_m": 0.3}  # near enough that the speck reads >= 40 points


def _segment(*things, params=None):
    depth = render_depth(list(things), camera_pose(**CLOSE), noise_m=0.002, rng=0)
    return segment_frame(depth, KINECT_SD, rng=0, params=params)


def test_the_default_list_and_its_order():
    assert [s.name for s in reject_passes(SegmentParams(), colour=True)] == ALL
    # the smear and table-edge rules need the colour image
    assert [s.name for s in reject_passes(SegmentParams(), colour=False)] == ALL[:4]


@pytest.mark.parametrize(
    ("option", "off", "gone"),
    [
        ("min_object_height_m", 0.0, ["reject_short"]),
        # the small-and-low rules and the smear rule measure the seen area
        ("min_cluster_area_m2", 0.0, ["reject_small", "reject_low", "reject_smear"]),
        ("small_low_area_m2", 0.0, ["reject_low", "reject_smear"]),
        ("drop_smears", False, ["reject_smear"]),
        ("drop_table_edges", False, ["reject_table_edge"]),
    ],
)
def test_an_option_at_its_off_value_leaves_its_passes_out(option, off, gone):
    p = dataclasses.replace(SegmentParams(), **{option: off})
    assert [s.name for s in reject_passes(p, colour=True)] == [n for n in ALL if n not in gone]


def test_every_pass_is_frozen_params_reading_the_configuration():
    p = SegmentParams()
    steps = {s.name: s for s in reject_passes(p, colour=True)}
    for step in steps.values():
        assert dataclasses.is_dataclass(step) and step.__dataclass_params__.frozen
    assert steps["reject_short"].min_height_m == p.min_object_height_m
    assert steps["reject_small"].min_area_m2 == p.min_cluster_area_m2
    assert steps["reject_low"].min_top_m == p.small_low_top_m
    assert steps["reject_table_edge"].max_top_m == p.small_low_top_m


def test_a_speck_and_a_plate_are_dropped_with_their_reasons_and_the_object_stays():
    res = _segment(OBJECT, SPECK)
    assert len(res.ids) == 1
    rej = res.rejected
    assert [str(r) for r in rej.rules] == ["reject_small"]
    reason = str(rej.reasons[0])
    assert reason.startswith("small: seen area ") and reason.endswith("under 2.0")
    assert 0.5 < float(reason.split()[3]) < 2.0  # cm^2
    # its points are recorded, and its pixels are the ones numbered in the label image
    assert len(rej.point_id) == int((rej.labels == 1).sum()) >= 40
    assert (res.labels[rej.labels > 0] == 0).all()
    assert 0.0 < rej.low_m[0] < rej.top_m[0] < 0.02
    plate = _segment(OBJECT, PLATE).rejected
    assert [str(r) for r in plate.rules] == ["reject_short"]
    assert str(plate.reasons[0]) == "short: under 10 % of its points reach 1.0 cm"
    # with the rule off the speck is an object
    kept = _segment(OBJECT, SPECK, params=SegmentParams(min_cluster_area_m2=0.0))
    assert len(kept.ids) == 2 and len(kept.rejected.reasons) == 0
    assert all(n in res.timings_ms for n in ALL[:3])


def test_the_artifact_lists_each_dropped_cluster_with_its_rule():
    res = _segment(OBJECT, SPECK)
    fr = result_to_frame(
        res, index=0, log_time_ns=0, intrinsics={}, camera_frame_id="cam", source_log="x",
        n_detections=None,
    )  # fmt: skip
    rej = fr.tables["rejected"]
    assert rej["rule"].tolist() == ["reject_small"]
    assert rej["reason"].tolist() == [str(res.rejected.reasons[0])]
    assert rej["point_count"][0] == len(fr.tables["rejected_points"]["rejected_id"])


def test_a_stand_in_pass_drops_what_it_says_and_the_clusters_are_read_once(monkeypatch):
    seen = {}

    @dataclasses.dataclass(frozen=True)
    class Biggest:
        name = "stand_in"

        def run(self, clusters: Clusters, ok):
            seen["counts"] = clusters.counts.copy()
            seen["area"] = clusters.seen_area_m2.copy()
            seen["labels"] = clusters.labels.copy()
            k = int(np.argmax(clusters.counts[1:])) + 1
            return {k: "the biggest"}

    monkeypatch.setattr(segmenter, "reject_passes", lambda p, *, colour: [Biggest()])
    res = _segment(OBJECT, SPECK)
    assert len(res.ids) == 1  # the object went, the speck (nothing drops it now) is left
    assert [str(r) for r in res.rejected.rules] == ["stand_in"]
    assert [str(r) for r in res.rejected.reasons] == ["the biggest"]
    labels = seen["labels"]
    counts = np.bincount(labels.ravel(), minlength=len(seen["counts"]))
    assert (counts[1:] == seen["counts"][1:]).all()
    assert seen["area"][1:].min() > 0 and np.isfinite(seen["area"]).all()
    assert "stand_in" in res.timings_ms


def test_the_boards_rules_are_passes_and_name_what_they_drop():
    from ecgrasp.segment.standing import board_rules

    feet, on_board = board_rules(
        max_foot_m=0.04, beyond_m=0.03, rim_top_m=0.03, plane_threshold_m=0.01, height_min_m=0.006
    )
    assert [s.name for s in feet] == ["reject_below", "reject_hanging"]
    assert [s.name for s in on_board] == ["reject_beyond", "reject_rim"]
    for step in feet + on_board:
        assert dataclasses.is_dataclass(step) and step.__dataclass_params__.frozen
    # a gripper hanging 10 cm over an object: dropped by the hanging rule, named so
    gripper = Thing("box", (0.0, 0.0), (0.10, 0.04, 0.06), base_z=0.10)
    res = _segment(OBJECT, gripper)
    assert len(res.ids) == 1
    assert [str(r) for r in res.rejected.rules] == ["reject_hanging"]
    assert str(res.rejected.reasons[0]).startswith("hanging: lowest point ")
