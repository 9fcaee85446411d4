"""A stereo camera's fattened edges: the background pixels that read an object's depth."""

from __future__ import annotations

import dataclasses

import numpy as np

from ecgrasp.segment.fattening import chromaticity, fattened_pixels, trim_fattened
from ecgrasp.segment.params import SegmentParams
from ecgrasp.segment.segmenter import segment_frame
from ecgrasp.simulate.layouts import random_layout
from ecgrasp.simulate.render import render_frame, stream_intrinsics

TABLE = (150, 110, 70)  # brown
BLUE = (40, 70, 180)


def _scene(object_rgb=BLUE, fat_px=2):
    """A 60x60 px object 0.6 m away on a table 1.0 m away; its cluster holds a ring of
    ``fat_px`` background pixels around it that read its depth (the fattening)."""
    h = w = 120
    rgb = np.empty((h, w, 3), np.uint8)
    rgb[:] = TABLE
    obj = np.zeros((h, w), bool)
    obj[30:90, 30:90] = True
    rgb[obj] = object_rgb
    cluster = np.zeros((h, w), bool)
    cluster[30 - fat_px : 90 + fat_px, 30 - fat_px : 90 + fat_px] = True
    depth = np.full((h, w), 1.0, np.float32)
    depth[cluster] = 0.6
    labels = cluster.astype(np.int32)
    return labels, depth, rgb, obj, cluster & ~obj


def test_the_fattened_ring_is_found_and_the_object_keeps_its_pixels():
    labels, depth, rgb, obj, ring = _scene()
    fat = fattened_pixels(labels, depth, rgb)
    assert not (fat & obj).any()
    assert (fat & ring).sum() / ring.sum() > 0.95
    # and trimmed in place: the cluster is the object again
    n_freed = trim_fattened(labels, 1, depth, rgb)
    assert n_freed == fat.sum()
    assert ((labels > 0) == (obj | (ring & ~fat))).all()


def test_an_object_of_the_tables_colour_keeps_its_outline():
    labels, depth, rgb, _, _ = _scene(object_rgb=(140, 104, 66))  # brown, a little darker
    assert not fattened_pixels(labels, depth, rgb).any()


def test_a_shaded_face_of_the_object_is_its_colour_not_the_tables():
    labels, depth, rgb, _, _ = _scene(fat_px=0)
    # the object's last two columns are its side face in shade: the same hue, a third as light
    rgb[30:90, 88:90] = np.asarray(BLUE) // 3
    assert abs(chromaticity(rgb[50, 89]) - chromaticity(rgb[50, 50])).max() < 2.0
    assert not fattened_pixels(labels, depth, rgb).any()


def test_an_outline_with_no_farther_reading_beside_it_is_left():
    labels, depth, rgb, _, _ = _scene()
    depth[:] = 0.6  # the "background" reads the object's depth all round: no depth edge
    assert not fattened_pixels(labels, depth, rgb).any()


def test_on_a_rendered_stereo_scene_the_clusters_hold_fewer_table_pixels():
    # a D435 scene (docs/simulate.md) whose smallest objects' clusters hold 18 % and 36 % table
    # pixels untrimmed
    intr = stream_intrinsics("d435")
    sc = random_layout(
        8, rng=175, gap_range_m=(0.01, 0.03), camera_intrinsics=intr, camera_standoff="near"
    )
    f = render_frame(sc, rng=175, resolution="d435")
    inst = f.instance_mask.astype(int)

    def table_shares(params):
        res = segment_frame(f.depth_m, f.intrinsics, rng=0, rgb=f.color_rgb, params=params)
        return [np.mean(inst[res.labels == k] == 0) for k in res.ids]

    off = table_shares(dataclasses.replace(SegmentParams(), trim_fattened=False))
    on = table_shares(SegmentParams())
    assert len(on) == len(off)
    assert max(off) > 0.2 and max(on) < max(off) - 0.05
    assert np.mean(on) < np.mean(off)
