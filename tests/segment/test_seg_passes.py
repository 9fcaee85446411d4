"""The rewrite passes of the clusters' box: one interface, the list from the configuration,
each timed by its name."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ecgrasp.segment.params import SegmentParams
from ecgrasp.segment.passes.box import ClusterBox
from ecgrasp.segment.segmenter import rewrite_passes, segment_frame
from ecgrasp.simulate import random_layout, render_frame

ALL = [
    "merge_overlapping",
    "split_bridged",
    "merge_rims",
    "merge_fragments",
    "merge_occluded",
    "touching",
    "stacked",
]


def test_the_default_list_and_its_order():
    assert [s.name for s in rewrite_passes(SegmentParams(), colour=True)] == ALL
    # the colour passes need the colour image
    assert [s.name for s in rewrite_passes(SegmentParams(), colour=False)] == ALL[:5]


@pytest.mark.parametrize(
    ("option", "off", "name"),
    [
        ("merge_overlap", 0.0, "merge_overlapping"),
        ("split_bridged_gap_m", 0.0, "split_bridged"),
        ("drop_flying_pixels", True, "split_bridged"),
        ("merge_rims", False, "merge_rims"),
        ("merge_fragments_area_m2", 0.0, "merge_fragments"),
        ("merge_occluded_max_seen", 0.0, "merge_occluded"),
        ("split_touching_area_m2", 0.0, "touching"),
        ("split_stacked_face_m2", 0.0, "stacked"),
    ],
)
def test_an_option_at_its_off_value_leaves_its_pass_out(option, off, name):
    p = dataclasses.replace(SegmentParams(), **{option: off})
    names = [s.name for s in rewrite_passes(p, colour=True)]
    assert name not in names and names == [n for n in ALL if n != name]


def test_every_pass_is_frozen_params_with_the_interface():
    for step in rewrite_passes(SegmentParams(), colour=True):
        assert dataclasses.is_dataclass(step) and step.__dataclass_params__.frozen
        assert isinstance(step.name, str) and isinstance(step.uses_runs, bool)
        assert callable(step.run)
    # the thresholds come from the configuration, derived ones computed once
    p = SegmentParams()
    by_name = {s.name: s for s in rewrite_passes(p, colour=True)}
    assert by_name["merge_overlapping"].min_overlap == p.merge_overlap
    assert by_name["merge_fragments"].min_spacing_m == pytest.approx(
        p.merge_fragments_spacing_share * p.cluster_tolerance_m / p.cluster_spacing_factor
    )


def test_each_pass_is_timed_by_name_and_an_identity_pass_changes_nothing(monkeypatch):
    scene = random_layout(6, rng=3, gap_range_m=(0.01, 0.03))
    fr = render_frame(scene, rng=3)
    res = segment_frame(fr.depth_m, fr.intrinsics, rgb=fr.color_rgb, rng=0)
    assert set(ALL) <= set(res.timings_ms)
    assert all(res.timings_ms[n] >= 0 for n in ALL)
    # a pass gets the box's labels and returns new ones of the same shape: the identity pass
    # in place of the list leaves the clustering as it comes from the components

    @dataclasses.dataclass(frozen=True)
    class Same:
        name = "same"
        uses_runs = True

        def run(self, labels, box, runs):
            assert isinstance(box, ClusterBox) and box.points_table_m.shape[:2] == labels.shape
            assert runs is not None
            return labels

    from ecgrasp.segment import segmenter

    off = dataclasses.replace(
        SegmentParams(),
        merge_overlap=0.0,
        split_bridged_gap_m=0.0,
        merge_rims=False,
        merge_fragments_area_m2=0.0,
        merge_occluded_max_seen=0.0,
        split_touching_area_m2=0.0,
        split_stacked_face_m2=0.0,
    )
    bare = segment_frame(fr.depth_m, fr.intrinsics, params=off, rng=0)
    monkeypatch.setattr(segmenter, "rewrite_passes", lambda p, colour: [Same()])
    same = segment_frame(fr.depth_m, fr.intrinsics, params=off, rng=0)
    assert np.array_equal(same.labels, bare.labels) and "same" in same.timings_ms


def test_the_find_passes_before_and_after_the_size_filter():
    from ecgrasp.segment.segmenter import find_passes

    p = SegmentParams()
    assert [s.name for s in find_passes(p, colour=True)] == ["sparse", "dark"]
    assert [s.name for s in find_passes(p, colour=True, after_filter=True)] == [
        "coloured",
        "flat",
    ]
    assert [s.name for s in find_passes(p, colour=False)] == ["sparse"]
    assert find_passes(p, colour=False, after_filter=True) == []
    off = dataclasses.replace(
        p, sparse_cell_m=0.0, dark_max_luma_ratio=0.0, coloured_min_hue_deg=0.0
    )
    assert [s.name for s in find_passes(off, colour=True)] == []
    assert [s.name for s in find_passes(off, colour=True, after_filter=True)] == ["flat"]
    for step in find_passes(p, colour=True) + find_passes(p, colour=True, after_filter=True):
        assert dataclasses.is_dataclass(step) and step.__dataclass_params__.frozen


def test_a_find_pass_sees_only_free_readings_and_its_objects_are_added(monkeypatch):
    from ecgrasp.segment import pass_order, segmenter
    from ecgrasp.segment.context import FrameContext

    scene = random_layout(5, rng=4, gap_range_m=(0.02, 0.04))
    fr = render_frame(scene, rng=4)
    base = segment_frame(fr.depth_m, fr.intrinsics, rng=0)
    seen = {}

    @dataclasses.dataclass(frozen=True)
    class OnePixel:  # "finds" an object on the first free reading (a stand-in plug-in)
        name = "one_pixel"

        def run(self, objects, free, frame):
            assert isinstance(frame, FrameContext)
            assert not (free & (objects > 0)).any() and not (free & ~frame.keep).any()
            seen["free"] = int(free.sum())
            out = np.zeros_like(objects)
            r, c = np.argwhere(free)[0]
            out[r, c] = 1
            return out, 1

    real = segmenter.find_passes

    def passes(p, colour, after_filter=False):
        return [OnePixel()] if after_filter else real(p, colour=colour)

    # (the passes before the size filter are run by the segmenter, those after it by
    # pass_order.after_filter)
    monkeypatch.setattr(segmenter, "find_passes", passes)
    monkeypatch.setattr(pass_order, "find_passes", passes)
    res = segment_frame(fr.depth_m, fr.intrinsics, rng=0)
    assert seen["free"] > 0 and "one_pixel" in res.timings_ms
    assert len(res.ids) == len(base.ids) + 1 and (res.labels == len(res.ids)).sum() == 1
    assert np.array_equal(np.where(res.labels == len(res.ids), 0, res.labels), base.labels)
