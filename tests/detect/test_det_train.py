"""Fine-tuning: a few steps on a tiny generated dataset; loss falls, the new class appears."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from ecgrasp.detect.dataset import read_coco_dataset, write_coco_dataset
from ecgrasp.detect.metrics import average_precision
from ecgrasp.detect.postprocess import box_iou
from ecgrasp.errors import ConfigError
from ecgrasp_cli.app import app

runner = CliRunner()


def striped_box_scene(rng: np.random.Generator, size: int = 200):
    """A grey noisy table with 1-2 magenta striped boxes (a class COCO does not have)."""
    im = rng.integers(90, 140, (size, size, 3)).astype(np.uint8)
    boxes = []
    for _ in range(int(rng.integers(1, 3))):
        w, h = (int(v) for v in rng.integers(40, 90, 2))
        x0, y0 = int(rng.integers(0, size - w)), int(rng.integers(0, size - h))
        im[y0 : y0 + h, x0 : x0 + w] = (230, 40, 200)
        im[y0 : y0 + h : 8, x0 : x0 + w] = (30, 30, 30)
        boxes.append([x0, y0, x0 + w, y0 + h])
    return im, np.array(boxes, np.float32), ["box"] * len(boxes)


@pytest.fixture()
def one_thread():
    import torch

    n = torch.get_num_threads()
    torch.set_num_threads(1)  # 2 threads thrash when the 2 shared cores are busy
    yield
    torch.set_num_threads(n)


@pytest.fixture()
def box_dataset(tmp_path):
    rng = np.random.default_rng(0)
    scenes = [striped_box_scene(rng) for _ in range(12)]
    return write_coco_dataset(
        tmp_path / "ds",
        [s[0] for s in scenes],
        [s[1] for s in scenes],
        [s[2] for s in scenes],
        categories=["box"],
    )


def test_fine_tuning_learns_a_new_class(box_dataset, tmp_path, one_thread):
    from ecgrasp.detect.detector import load_detector

    out = tmp_path / "box.pt"
    r = runner.invoke(
        app,
        ["detector", "train", str(box_dataset), "-o", str(out), "--steps", "15",
         "--batch-size", "4", "--lr", "3e-3", "--json"],
    )  # fmt: skip
    assert r.exit_code == 0, r.output
    res = json.loads(r.stdout)
    losses = res["losses"]
    assert len(losses) == 15
    assert np.mean(losses[-3:]) < 0.75 * np.mean(losses[:3])  # measured 5.2 -> 2.9
    assert res["classes"] == ["box"] and res["val_images"] == 2
    assert res["map50"]["box"] > 0.5  # measured 0.79
    det = load_detector(out)
    assert det.class_names == ["background", "box"] and det.coco_ids == [0, -1]
    im, gt, _ = striped_box_scene(np.random.default_rng(99))
    d = det.detect(im, score_threshold=0.3)
    assert set(d.labels) == {"box"} and np.all(d.coco_ids == -1)
    for g in gt:  # every box of an unseen image is found
        assert box_iou(g, d.boxes_xyxy_px).max() >= 0.5
    info = runner.invoke(app, ["detector", "info", "--weights", str(out), "--json"])
    assert json.loads(info.stdout)["classes"] == [{"index": 1, "name": "box", "coco_id": -1}]


def test_class_head_starts_from_coco_rows_for_known_classes():
    import torch

    from ecgrasp.detect.checkpoint import load_checkpoint
    from ecgrasp.detect.train import init_class_head

    ck = load_checkpoint()
    sd = init_class_head(ck.state_dict, ck.class_names, ["cup", "box"])
    w_old = ck.state_dict["class_heads.1.pointwise.weight"]
    w = sd["class_heads.1.pointwise.weight"]
    b = sd["class_heads.1.pointwise.bias"]
    assert w.shape[0] == 6 * 3
    for a in range(6):  # per anchor: background, cup, box
        assert torch.equal(w[a * 3 + 0], w_old[a * 91 + 0])
        assert torch.equal(w[a * 3 + 1], w_old[a * 91 + 47])
        assert torch.count_nonzero(w[a * 3 + 2]) == 0
        assert abs(float(b[a * 3 + 2]) - np.log(0.01 / 0.99)) < 1e-6
    assert torch.equal(
        sd["box_heads.1.pointwise.weight"], ck.state_dict["box_heads.1.pointwise.weight"]
    )


def test_every_box_gets_an_anchor():
    from ecgrasp.detect.anchors import ssd_anchors
    from ecgrasp.detect.train import match_anchors

    anchors = ssd_anchors()
    boxes = np.array([[0.1, 0.1, 0.15, 0.14], [0.2, 0.3, 0.9, 0.8]])  # tiny and large
    m = match_anchors(anchors, boxes)
    assert (m == 0).any() and (m == 1).sum() > 3
    assert match_anchors(anchors, np.zeros((0, 4))).max() == -1


def test_augmentation_keeps_boxes_in_the_image():
    from ecgrasp.detect.train import augment_sample

    rng = np.random.default_rng(3)
    im, boxes, labels = striped_box_scene(rng)
    for _ in range(20):
        a, b, lb = augment_sample(im, boxes, labels, rng)
        h, w = a.shape[:2]
        assert a.dtype == np.uint8 and len(b) == len(lb)
        assert np.all(b >= -1e-6) and np.all(b[:, [0, 2]] <= w) and np.all(b[:, [1, 3]] <= h)


def test_average_precision_values():
    gt = [(np.array([[0, 0, 10, 10], [20, 20, 30, 30.0]]), np.array(["cup", "cup"]))]
    perfect = [(gt[0][0], gt[0][1], np.array([0.9, 0.8]))]
    assert average_precision(perfect, gt)["mAP"] == 1.0
    # one hit, ranked below a false positive: precision 1/2 at recall 1/2
    half = [(np.array([[50, 50, 60, 60], [0, 0, 10, 10.0]]), np.array(["cup", "cup"]),
             np.array([0.9, 0.8]))]  # fmt: skip
    assert average_precision(half, gt)["cup"] == pytest.approx(0.25)


def test_dataset_without_annotations_is_named(tmp_path):
    with pytest.raises(ConfigError, match=r"has no annotations\.json"):
        read_coco_dataset(tmp_path)


def test_dataset_with_a_missing_image_is_named(box_dataset):
    (box_dataset / "images" / "000003.png").unlink()
    with pytest.raises(ConfigError, match=r"image 000003\.png not found"):
        read_coco_dataset(box_dataset)


def test_dataset_round_trip(box_dataset):
    ds = read_coco_dataset(box_dataset)
    assert ds.categories == ("box",) and len(ds.samples) == 12
    assert all(s.boxes_xyxy_px.shape[1] == 4 and set(s.labels) == {"box"} for s in ds.samples)
