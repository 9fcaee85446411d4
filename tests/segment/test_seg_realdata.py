"""Segmentation of the real frames under ../shared/realdata (still frames, not logs).

Expected values were checked by eye on overlays of the label images (see docs/perception.md):
the table plane's distance from the camera, and for frames whose objects stand apart, one
anchor pixel per object (each must fall in its own cluster) and the number of clusters of at
least 1500 pixels (a split object would add one, a merge remove one).
"""

import glob
import json
from pathlib import Path

import numpy as np
import pytest

from ecgrasp.camera import CameraIntrinsics
from ecgrasp.segment.segmenter import segment_frame

REAL = Path(__file__).resolve().parents[2] / ".." / "shared" / "realdata"
pytestmark = pytest.mark.skipif(not REAL.is_dir(), reason="../shared/realdata not present")

BIG = 1500  # pixels: every object in these VGA frames is bigger; noise blobs are smaller


def uois(i):
    cp = json.loads((REAL / "uois" / "camera_params.json").read_text())
    K = CameraIntrinsics(640, 480, cp["fx"], cp["fy"], cp["x_offset"], cp["y_offset"])
    d = np.load(REAL / "uois" / f"image_{i:04d}.npy", allow_pickle=True).item()
    return d["depth"].astype(np.float32) / 1000.0, K


def pcl(i):
    import cv2

    p = sorted(glob.glob(str(REAL / "pcl-grabber" / "*_depth.tiff")))[i]
    depth = cv2.imread(p, cv2.IMREAD_UNCHANGED).astype(np.float32) / 1000.0
    return depth, CameraIntrinsics(640, 480, 525.0, 525.0, 320.0, 240.0)


# frame -> camera's distance from the table plane (m), checked on the overlays
UOIS_TABLE_D = [0.697, 0.697, 0.577, 0.578, 0.384, 0.457, 0.650, 0.331, 0.447]
PCL_TABLE_D = [0.715, 0.712, 0.711]

# frames whose objects all stand apart: (u, v) of each object, and the count of big clusters
UOIS_ANCHORS = {
    0: [  # cheez-it, teal bowl, drill, white bowl, mustard, soup can, white mug, spam,
        # dark mug, small can
        (496, 239),
        (232, 371),
        (357, 154),
        (425, 361),
        (286, 109),
        (539, 364),
        (306, 248),
        (79, 311),
        (205, 190),
        (173, 262),
    ],
    1: [  # cheez-it, teal bowl, white bowl, drill, mustard, blue mug, white mug, spam,
        # tomato can, small can
        (476, 317),
        (182, 350),
        (307, 413),
        (390, 173),
        (282, 177),
        (330, 272),
        (222, 224),
        (80, 320),
        (170, 183),
        (152, 240),
    ],
    5: [(446, 198), (243, 128), (127, 91)],  # long box, red box, bag
}


def _label_at(labels, u, v):
    win = labels[v - 2 : v + 3, u - 2 : u + 3].ravel()
    win = win[win > 0]
    return int(np.bincount(win).argmax()) if len(win) else 0


@pytest.mark.parametrize("i", range(9))
def test_uois_table_found(i):
    depth, K = uois(i)
    res = segment_frame(depth, K, rng=0)
    assert res.status == "ok"
    assert res.plane_camera[3] == pytest.approx(UOIS_TABLE_D[i], abs=0.01)
    if i in UOIS_ANCHORS:
        anchors = UOIS_ANCHORS[i]
        got = [_label_at(res.labels, u, v) for u, v in anchors]
        assert all(g > 0 for g in got), got
        assert len(set(got)) == len(anchors), got  # no two objects merged
        assert int((res.point_counts >= BIG).sum()) == len(anchors)  # nothing split


@pytest.mark.parametrize("i", range(3))
def test_pcl_grabber_laptop_and_box_are_one_object_each(i):
    depth, K = pcl(i)
    res = segment_frame(depth, K, rng=0)
    assert res.status == "ok"
    assert res.plane_camera[3] == pytest.approx(PCL_TABLE_D[i], abs=0.01)
    laptop = _label_at(res.labels, 250, 225)
    box = _label_at(res.labels, 430, 248)
    assert laptop > 0 and box > 0 and laptop != box
    # in front of the back wall (rows below 150) there are exactly these two big clusters
    front = [
        k
        for k, n in zip(res.ids, res.point_counts, strict=True)
        if n >= BIG and np.nonzero(res.labels == k)[0].mean() > 150
    ]
    assert sorted(front) == sorted([laptop, box])


# blue_mug, white_bowl, white_mug: the rim has no depth readings; the inside and the outer
# front wall are two clusters that merge_rims joins (their highest points lie on one circle)
GRASPNET = [
    "cheezit",
    "cylinder",
    "green_bowl",
    "mustard",
    "pepper",
    "red_mug",
    "sugar",
    "blue_mug",
    "white_bowl",
    "white_mug",
]


@pytest.mark.parametrize("name", GRASPNET)
def test_graspnet_object_cluster_matches_its_true_mask(name):
    d = np.load(REAL / "6dof-graspnet" / f"{name}.npy", allow_pickle=True, encoding="latin1")
    d = d.item()
    Km = d["intrinsics_matrix"]
    K = CameraIntrinsics(640, 480, Km[0, 0], Km[1, 1], Km[0, 2], Km[1, 2])
    pc = d["smoothed_object_pc"]
    u = np.round(pc[:, 0] / pc[:, 2] * Km[0, 0] + Km[0, 2]).astype(int)
    v = np.round(pc[:, 1] / pc[:, 2] * Km[1, 1] + Km[1, 2]).astype(int)
    ok = (u >= 0) & (u < 640) & (v >= 0) & (v < 480)
    truth = np.zeros((480, 640), bool)
    truth[v[ok], u[ok]] = True
    res = segment_frame(d["depth"], K, rng=0)
    assert res.status == "ok"
    ious = [((res.labels == k) & truth).sum() / ((res.labels == k) | truth).sum() for k in res.ids]
    assert max(ious) >= 0.85
