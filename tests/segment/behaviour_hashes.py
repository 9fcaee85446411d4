"""Label and fit hashes of the default segment + fit on fixed frames: the behaviour record.

A speed-up or a refactor of ``ecgrasp.segment`` must leave these unchanged (issues 18 and 19:
"results byte-identical or documented"). ``python -m tests.segment.behaviour_hashes`` records
them into ``data/behaviour_hashes.json`` — only when a change of behaviour is intended, and
said in its commit.

The frames: the 9 real ``uois`` frames with their colour images and without, the 10 real
``6dof-graspnet`` frames and the 3 ``pcl-grabber`` frames (with colour), when ``../shared`` is
there; and simulated 8-object scenes, which need nothing: 12 depth only (seeds 1000-1011) and
200 with their colour images (seeds 1000-1199). Recorded at 5365d2d, before issue 19's passes
and that round's speed-ups, and reproduced by them; recorded again when the table plane's final
fit became Tukey's M-estimate of the table's largest patch (``segment/plane_refine.py``, the
same plane for every seed: issue 16), which moves every plane by a little and so every digest;
and when the flat-object search took 2x2 blocks for every other pixel (the same cells in a
turned image), which changed ``uois`` frames 6 and 7 with colour only: their markers gained
or lost a few dozen boundary pixels; and when the sparse pass let a large group touch the
cells next to a found object with a few of its points (``passes/find_sparse.py``), which
changed simulated scenes 1024, 1074, 1088 and 1089 (3 objects missed before found, one of
them merged with a neighbour); and when a cluster no higher than the table's noise at its
depth became noise (``passes/reject_noise.py``), which changed ``uois`` frame 8 without
colour only: a sliver on the table's far edge is no longer an object; and when the clusters'
fattened edges were freed with the colour image (``segment/fattening.py``), which changes
every frame with colour by a few outline pixels of its objects (59-520 a ``uois`` frame); and
when a ball's footprint became the sphere resting on the table that fits its points
(``fit/sphere.py``, ``resting_sphere``), which changes the fits (not the labels) of every
simulated scene with a ball and no real frame; and when the balls the free fit's tests miss
got a second look by the resting fit (``fit/sphere.py``, ``_resting_accept``), which changes
the fits of simulated scenes with such a ball and of two ``pcl-grabber`` frames (a chair glide
fitted as a 5 cm ball), no label; and when, with the colour image, the parts that
``merge_occluded`` joins had to be of one colour (``segment/occlusion.py``, ``_one_colour``),
which changes simulated scenes 1015, 1138 and 1156 with colour only: two objects either side of
a nearer one, each pair one object before, are two (an apple and an orange, a box and a bowl);
and when a ball seen only as a cap at its side, fitting its sphere tightly, became a ball
(``fit/sphere.py``, ``ROUND_MIN_EXTENT_TIGHT``, ``ROUND_TIGHT_MIN_SPAN_RAD``), which changes the
fit of simulated scene 1139 with colour only: an 85 mm apple, a 56 x 18 mm rectangle of its cap
before, is an 87 mm ball 4 mm from its centre; and when a flat top was no ball's crown
(``fit/sphere.py``, ``_flat_topped``), which changes the fit of ``uois`` frame 7 without colour
only: its tapered cup, taken for an 85 mm ball by the second look, is a rectangle again; and
when a ball hidden in part behind nearer objects became the resting sphere that the view
explains (``fit/hidden_ball.py``; the fit now reads the frame's labels and depth), which
changes the fits of simulated scenes 1043, 1060, 1085, 1105, 1154, 1166, 1174 and 1178 with
colour only: eight balls (seven of them the target apple), strips 16-33 mm wide before, are
balls 0-7 mm wider than they are, their centres 1.1-9.2 mm off; no label, no real frame.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np

from tests import shared_data

RECORD = Path(__file__).parent / "data" / "behaviour_hashes.json"
SIM_SEEDS = tuple(range(1000, 1012))
#: the simulated scenes segmented with their colour images (the default users run)
SIM_COLOUR_SEEDS = tuple(range(1000, 1200))


def _digest(res, tab) -> str:
    """sha256 of the label image, the object ids, sources and labels, and the fitted
    footprints rounded to 1e-6 (m, rad): integers exactly, floats to well under any tolerance."""
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(res.labels, dtype=np.int32).tobytes())
    h.update(json.dumps([int(i) for i in res.ids]).encode())
    h.update(json.dumps([str(s) for s in res.sources]).encode())
    h.update(json.dumps([str(s) for s in res.object_labels]).encode())
    for key in sorted(tab):
        col = np.asarray(tab[key])
        if col.dtype.kind == "f":
            h.update(key.encode() + np.round(col.astype(np.float64), 6).tobytes())
        elif col.dtype.kind in "iub":
            h.update(key.encode() + col.astype(np.int64).tobytes())
        else:
            h.update(key.encode() + json.dumps([str(v) for v in col.tolist()]).encode())
    return h.hexdigest()


def run_segment_fit(depth_m, K, *, rgb=None, T_base_from_camera=None, rng=0, params=None):
    from ecgrasp.camera import depth_mm_of
    from ecgrasp.segment.segmenter import segment_frame
    from ecgrasp.stages.fit import camera_view, fit_objects

    res = segment_frame(
        depth_m, K, T_base_from_camera=T_base_from_camera, rng=rng, rgb=rgb, params=params
    )
    view = None
    if res.status == "ok":  # (as the segment artifact records the frame for the fit)
        view = camera_view(res.labels, depth_mm_of(depth_m), K.to_dict(), res.T_table_from_camera)
    tab = fit_objects(
        res.points_table_m,
        res.point_object_id,
        {"id": res.ids, "label": res.object_labels, "source": res.sources, "score": res.scores},
        T_base_from_table=res.T_base_from_table,
        noise_sigma_m=res.plane_rms_m if np.isfinite(res.plane_rms_m) else 0.0,
        view=view,
    )
    return res, tab


def real_cases() -> Iterator[tuple[str, Callable[[], str]]]:
    """(name, compute its digest) for the real frames in ``../shared`` (none when absent)."""
    if shared_data.UOIS.is_dir():
        for i in range(9):
            for colour in (True, False):

                def one(i=i, colour=colour):
                    d, K, rgb = shared_data.uois_frame(i)
                    return _digest(*run_segment_fit(d, K, rgb=rgb if colour else None))

                yield f"uois/{i}/{'colour' if colour else 'depth'}", one
    if shared_data.GRASPNET_DIR.is_dir():
        for path in sorted(shared_data.GRASPNET_DIR.glob("*.npy")):

            def one(path=path):
                d, K, rgb = shared_data.graspnet_frame(path)
                return _digest(*run_segment_fit(d, K, rgb=rgb))

            yield f"6dof-graspnet/{path.stem}", one
    if shared_data.PCL_GRABBER.is_dir():
        for path in shared_data.pcl_grabber_paths():

            def one(path=path):
                d, K, rgb = shared_data.pcl_grabber_frame(path)
                return _digest(*run_segment_fit(d, K, rgb=rgb))

            yield f"pcl-grabber/{Path(path).name}", one


def sim_cases() -> Iterator[tuple[str, Callable[[], str]]]:
    """(name, compute its digest) for the simulated scenes: depth only (``sim/SEED``) and with
    the rendered colour image (``sim-colour/SEED``)."""
    from ecgrasp import simulate

    for seeds, colour, prefix in (
        (SIM_SEEDS, False, "sim"),
        (SIM_COLOUR_SEEDS, True, "sim-colour"),
    ):
        for seed in seeds:

            def one(seed=seed, colour=colour):
                scene = simulate.random_layout(8, rng=seed, gap_range_m=(0.01, 0.03))
                fr = simulate.render_frame(scene, rng=seed)
                res, tab = run_segment_fit(
                    fr.depth_m,
                    fr.intrinsics,
                    rgb=fr.color_rgb if colour else None,
                    T_base_from_camera=fr.T_base_from_camera,
                    rng=seed,
                )
                return _digest(res, tab)

            yield f"{prefix}/{seed}", one


def main() -> None:
    record = {name: fn() for name, fn in [*real_cases(), *sim_cases()]}
    RECORD.parent.mkdir(parents=True, exist_ok=True)
    RECORD.write_text(json.dumps(record, indent=1, sort_keys=True) + "\n")
    print(f"{len(record)} digests -> {RECORD}")


if __name__ == "__main__":
    main()
