"""Segment + fit on simulated Kinect v2 frames (ecgrasp.simulate), against the ground truth.

A small version of bench/bench_perception.py's 50-scene accuracy run: 3 seeded random scenes of
8 objects with 1-3 cm gaps, the simulator's ToF noise, extrinsics as a log would carry them.
"""

import numpy as np
import pytest

from ecgrasp import simulate
from ecgrasp.segment.segmenter import segment_frame
from ecgrasp.stages.fit import fit_objects


def _run(seed):
    scene = simulate.random_layout(8, rng=seed, gap_range_m=(0.01, 0.03))
    frame = simulate.render_frame(scene, rng=seed)
    res = segment_frame(
        frame.depth_m, frame.intrinsics, T_base_from_camera=frame.T_base_from_camera, rng=seed
    )
    tab = fit_objects(
        res.points_table_m,
        res.point_object_id,
        {"id": res.ids},
        T_base_from_table=res.T_base_from_table,
        noise_sigma_m=res.plane_rms_m,
    )
    return scene, frame, res, tab


@pytest.fixture(scope="module")
def runs():
    return [_run(seed) for seed in (101, 102, 103)]


def test_every_visible_object_is_one_cluster_and_no_phantoms(runs):
    found = total = 0
    for scene, frame, res, _ in runs:
        inst = frame.instance_mask.astype(int)
        visible = np.bincount(inst[np.isfinite(frame.depth_m)], minlength=9)
        owners = {}
        for k in res.ids:
            b = np.bincount(inst[res.labels == k], minlength=9)
            assert b.argmax() != 0, "a phantom cluster (mostly table/background)"
            owners.setdefault(int(b.argmax()), []).append(b.max() / b.sum())
        for o in scene.objects:
            if visible[o.id] < 150:
                continue
            total += 1
            got = owners.get(o.id, [])
            found += len(got) == 1 and got[0] >= 0.8
    assert total >= 20
    assert found / total >= 0.95


def test_centres_yaws_and_sizes_against_the_truth(runs):
    ce, ye, se = [], [], []
    for scene, _, _, tab in runs:
        for o in scene.objects:
            c_true = (scene.T_base_from_table @ np.r_[o.center_table_m, 1.0])[:2]
            d = np.linalg.norm(tab["center_base_m"][:, :2] - c_true, axis=1)
            j = int(np.argmin(d))
            if d[j] > 0.03:  # not found (or hidden): counted by the test above
                continue
            ce.append(d[j])
            se += list(np.abs(tab["size_m"][j, :2] - o.size_m[:2]))
            if o.shape == "box" and o.size_m[0] / o.size_m[1] >= 1.3:
                dy = (tab["yaw_rad"][j] - o.yaw_rad + np.pi / 2) % np.pi - np.pi / 2
                ye.append(abs(np.degrees(dy)))
    assert np.median(ce) <= 0.006
    assert np.median(se) <= 0.008
    if ye:
        assert np.median(ye) <= 3.0
