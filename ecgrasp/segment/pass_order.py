"""The passes of one frame's segmentation in order, as the configuration sets them, and how
each kind is run: the rewrite passes on the clusters' box, the find passes on the free
readings, the reject passes of the size filter; every pass timed by its name."""

from __future__ import annotations

import time

import numpy as np

from ecgrasp.segment.context import FrameContext
from ecgrasp.segment.fattening import trim_fattened
from ecgrasp.segment.label_runs import label_runs, merged_runs
from ecgrasp.segment.params import SegmentParams
from ecgrasp.segment.pass_knobs import tuned
from ecgrasp.segment.passes import (
    find_coloured,
    find_dark,
    find_flat,
    find_sparse,
    reject_low,
    reject_noise,
    reject_short,
    reject_small,
    reject_smear,
    reject_table_edge,
)
from ecgrasp.segment.passes import merge_fragments as merge_fragments_pass
from ecgrasp.segment.passes import merge_occluded as merge_occluded_pass
from ecgrasp.segment.passes import merge_overlapping as merge_overlapping_pass
from ecgrasp.segment.passes import merge_rims as merge_rims_pass
from ecgrasp.segment.passes import split_bridged as split_bridged_pass
from ecgrasp.segment.passes import split_stacked as split_stacked_pass
from ecgrasp.segment.passes import split_touching as split_touching_pass
from ecgrasp.segment.passes.box import ClusterBox, RewritePass
from ecgrasp.segment.passes.find import FindPass
from ecgrasp.segment.passes.reject import Clusters, RejectPass


def elapsed_ms(t0: float) -> float:
    """Milliseconds since ``t0`` (``time.perf_counter()``), to the microsecond."""
    return round((time.perf_counter() - t0) * 1000.0, 3)


def _add_objects(rest: np.ndarray, n_rest: int, new: np.ndarray, n_new: int) -> int:
    """Write the new objects ``new`` (1..n_new, 0 = none) into ``rest`` after its n_rest
    clusters, in place; the new count."""
    if n_new:
        sel = new > 0
        rest[sel] = new[sel] + n_rest
    return n_rest + n_new


def reject_passes(p: SegmentParams, *, colour: bool) -> list[RejectPass]:
    """The reject passes of the size filter, in order, as ``p`` sets them (a pass whose
    parameters are off is left out; the colour passes need the colour image)."""
    area = p.min_cluster_area_m2 > 0
    small_low = area and p.small_low_area_m2 > 0
    steps: list[RejectPass | None] = [
        reject_short.Params(min_height_m=p.min_object_height_m)
        if p.min_object_height_m > 0
        else None,
        reject_noise.Params(),
        reject_small.Params(min_area_m2=p.min_cluster_area_m2) if area else None,
        reject_low.Params(max_area_m2=p.small_low_area_m2, min_top_m=p.small_low_top_m)
        if small_low
        else None,
        reject_smear.Params(max_area_m2=p.small_low_area_m2)
        if small_low and colour and p.drop_smears
        else None,
        reject_table_edge.Params(max_top_m=p.small_low_top_m)
        if colour and p.drop_table_edges
        else None,
    ]
    return [tuned(s, p.tuning) for s in steps if s is not None]


def run_rejects(
    clusters: Clusters, passes: list[RejectPass], timings: dict[str, float]
) -> tuple[np.ndarray, dict[int, tuple[str, str]]]:
    """Run the reject passes in order on the clusters still kept, each timed by its name:
    which are kept, (n,) bool, and the dropped ones {k: (pass name, reason)}."""
    ok = np.ones(clusters.n, dtype=bool)
    dropped: dict[int, tuple[str, str]] = {}
    for step in passes:
        t0 = time.perf_counter()
        for k, why in step.run(clusters, ok).items():
            ok[k - 1] = False
            dropped[k] = (step.name, why)
        timings[step.name] = elapsed_ms(t0)
    return ok, dropped


def rewrite_passes(p: SegmentParams, *, colour: bool) -> list[RewritePass]:
    """The rewrite passes of the clusters' box, in order, as ``p`` sets them (a pass whose
    parameters are off is left out; the colour passes need the colour image)."""
    bridged = p.split_bridged_gap_m > 0 and not p.drop_flying_pixels
    steps: list[RewritePass | None] = [
        merge_overlapping_pass.Params(min_overlap=p.merge_overlap) if p.merge_overlap > 0 else None,
        split_bridged_pass.Params(
            min_gap_m=p.split_bridged_gap_m,
            min_points=p.min_cluster_points,
            tolerance_m=p.cluster_tolerance_m,
            spacing_factor=p.cluster_spacing_factor,
            min_tolerance_m=p.cluster_tolerance_min_m,
        )
        if bridged
        else None,
        # after the cut: the two halves of a hollow object stand apart, but on one rim
        merge_rims_pass.Params() if p.merge_rims else None,
        merge_fragments_pass.Params(
            max_area_m2=p.merge_fragments_area_m2,
            min_spacing_m=p.merge_fragments_spacing_m,
        )
        if p.merge_fragments_area_m2 > 0
        else None,
        merge_occluded_pass.Params(max_seen_through=p.merge_occluded_max_seen)
        if p.merge_occluded_max_seen > 0
        else None,
        split_touching_pass.Params(min_part_area_m2=p.split_touching_area_m2)
        if colour and p.split_touching_area_m2 > 0
        else None,
        split_stacked_pass.Params(min_face_area_m2=p.split_stacked_face_m2)
        if colour and p.split_stacked_face_m2 > 0
        else None,
    ]
    return [tuned(s, p.tuning) for s in steps if s is not None]


def run_rewrites(
    labels: np.ndarray,
    box: ClusterBox,
    passes: list[RewritePass],
    timings: dict[str, float],
) -> np.ndarray:
    """Run the rewrite passes in order on the box's labels, each timed by its name; the label
    runs (``cluster.label_runs``) are shared while the labels stay the same, and regrouped
    after a change for the passes still to come that read them."""
    runs = label_runs(labels, box.points_table_m) if any(s.uses_runs for s in passes) else None
    for i, step in enumerate(passes):
        t0 = time.perf_counter()
        new = step.run(labels, box, runs if step.uses_runs else None)
        if any(s.uses_runs for s in passes[i + 1 :]) and not np.array_equal(new, labels):
            # after a merge: regrouped from the runs of the old labels (the same arrays)
            merged = merged_runs(runs, labels, new)
            runs = merged if merged is not None else label_runs(new, box.points_table_m)
        labels = new
        timings[step.name] = elapsed_ms(t0)
    return labels


def find_passes(p: SegmentParams, *, colour: bool, after_filter: bool = False) -> list[FindPass]:
    """The find passes, in order, as ``p`` sets them: those before the size filter (sparse
    readings, dark objects), or with ``after_filter`` those after it (coloured and flat
    objects, in the readings the filter left free). The colour passes need the colour image."""
    if after_filter:
        steps: list[FindPass | None] = [
            find_coloured.Params(min_hue_deg=p.coloured_min_hue_deg)
            if colour and p.coloured_min_hue_deg > 0
            else None,
            find_flat.Params(min_area_m2=p.flat_min_area_m2, peel_outside_m=p.flat_peel_m)
            if colour and p.flat_min_area_m2 > 0
            else None,
        ]
    else:
        steps = [
            find_sparse.Params(cell_m=p.sparse_cell_m, min_points=p.min_cluster_points)
            if p.sparse_cell_m > 0
            else None,
            find_dark.Params(max_luma_ratio=p.dark_max_luma_ratio)
            if colour and p.dark_max_luma_ratio > 0
            else None,
        ]
    return [tuned(s, p.tuning) for s in steps if s is not None]


def run_finds(
    objects: np.ndarray,
    n: int,
    frame: FrameContext,
    passes: list[FindPass],
    timings: dict[str, float],
) -> int:
    """Run the find passes in order, each on the kept readings no object holds yet, adding
    their objects to ``objects`` (in place, after its ``n``) and timing each by its name;
    the new count."""
    for step in passes:
        t0 = time.perf_counter()
        new, n_new = step.run(objects, frame.keep & (objects == 0), frame)
        n = _add_objects(objects, n, new, n_new)
        timings[step.name] = elapsed_ms(t0)
    return n


def after_filter(
    objects: np.ndarray, n: int, frame: FrameContext, p: SegmentParams, timings: dict[str, float]
) -> int:
    """What follows the size filter, on ``objects`` (1..n), in place: the find passes after it
    (in the readings of the small clusters it dropped, free again), then, with the colour
    image and ``p.trim_fattened``, the clusters' fattened edges freed (``fattening.py``, timed
    as ``trim_fattened``; last, so the size filter read the sizes the clusters were found
    with). The new count."""
    after = find_passes(p, colour=frame.rgb is not None, after_filter=True)
    n = run_finds(objects, n, frame, after, timings)
    if frame.rgb is not None and n and p.trim_fattened:
        t0 = time.perf_counter()
        trim_fattened(objects, n, frame.depth_m, np.asarray(frame.rgb))
        timings["trim_fattened"] = elapsed_ms(t0)
    return n
