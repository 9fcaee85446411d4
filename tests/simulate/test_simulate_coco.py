"""COCO export of rendered random scenes: boxes and RLE from the instance masks."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from ecgrasp.errors import ArtifactError, ConfigError
from ecgrasp.simulate import CATALOGUE, random_layout
from ecgrasp.simulate.coco import export_coco, mask_annotations, mask_to_rle
from ecgrasp.simulate.render import cast_view

ECGRASP = str(Path(sys.executable).parent / "ecgrasp")


def _rle_decode(rle):
    h, w = rle["size"]
    flat = np.zeros(h * w, dtype=bool)
    pos, val = 0, False
    for c in rle["counts"]:
        flat[pos : pos + c] = val
        pos += c
        val = not val
    assert pos == h * w
    return flat.reshape((w, h)).T


def test_rle_and_boxes_from_a_mask():
    mask = np.zeros((6, 8), np.uint16)
    mask[1:4, 2:7] = 3
    mask[0, 0] = 5  # starts with foreground in column-major order for id 5
    mask[5, 7] = 9  # too small below min_pixels=2
    anns = mask_annotations(mask, min_pixels=1)
    by_id = {a["id"]: a for a in anns}
    assert by_id[3]["bbox"] == [2, 1, 5, 3] and by_id[3]["area"] == 15
    assert by_id[5]["rle"]["counts"][0] == 0
    for a in anns:
        assert np.array_equal(_rle_decode(a["rle"]), mask == a["id"])
    assert {a["id"] for a in mask_annotations(mask, min_pixels=2)} == {3}
    assert mask_to_rle(np.zeros((2, 2), bool))["counts"] == [4]


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    out = tmp_path_factory.mktemp("coco") / "ds"
    summary = export_coco(out, n_objects=4, scenes=2, seed=3)
    return out, summary


def test_export_matches_the_rendered_masks(dataset):
    out, summary = dataset
    doc = json.loads((out / "annotations.json").read_text())
    assert summary["images"] == 2 and len(doc["images"]) == 2
    assert [c["name"] for c in doc["categories"]] == list(CATALOGUE)
    assert len(doc["annotations"]) == summary["annotations"]
    cats = {c["id"]: c["name"] for c in doc["categories"]}
    for img in doc["images"]:
        rgb = cv2.imread(str(out / img["file_name"]))
        assert rgb.shape == (img["height"], img["width"], 3) == (424, 512, 3)
        i = img["id"] - 1
        scene = random_layout(4, rng=np.random.default_rng([3, i]))
        mask = cast_view(scene).instance_mask
        anns = [a for a in doc["annotations"] if a["image_id"] == img["id"]]
        visible = [o for o in scene.objects if (mask == o.id).sum() >= 20]
        assert sorted(cats[a["category_id"]] for a in anns) == sorted(o.label for o in visible)
        assert sum(a["is_target"] for a in anns) == 1
        for a in anns:
            m = _rle_decode(a["segmentation"])
            assert a["area"] == m.sum()
            ys, xs = np.nonzero(m)
            assert a["bbox"] == [
                xs.min(),
                ys.min(),
                xs.max() - xs.min() + 1,
                ys.max() - ys.min() + 1,
            ]


def test_export_is_deterministic_and_refuses_to_overwrite(dataset, tmp_path):
    out, _ = dataset
    again = tmp_path / "again"
    export_coco(again, n_objects=4, scenes=2, seed=3)
    assert (again / "annotations.json").read_bytes() == (out / "annotations.json").read_bytes()
    assert (again / "images/000001.png").read_bytes() == (out / "images/000001.png").read_bytes()
    with pytest.raises(ArtifactError, match="already exists; pass --overwrite"):
        export_coco(again, n_objects=4, scenes=1, seed=3)
    export_coco(again, n_objects=3, scenes=1, seed=4, overwrite=True)
    assert sorted(p.name for p in (again / "images").iterdir()) == ["000000.png"]
    other = tmp_path / "precious"
    other.mkdir()
    (other / "notes.txt").write_text("keep me")
    with pytest.raises(ArtifactError, match="is not a COCO dataset written by ecgrasp"):
        export_coco(other, n_objects=3, scenes=1, overwrite=True)
    assert (other / "notes.txt").exists()
    with pytest.raises(ConfigError, match="scenes must be at least 1, got 0"):
        export_coco(tmp_path / "z", n_objects=3, scenes=0)
    with pytest.raises(ArtifactError, match="does not exist; create it first"):
        export_coco(tmp_path / "no" / "z", n_objects=3, scenes=1)
    assert not list(tmp_path.glob(".*.part"))


def test_cli_coco(tmp_path):
    out = tmp_path / "c"
    r = subprocess.run(
        [
            ECGRASP,
            "simulate",
            "--coco-dataset",
            str(out),
            "--random",
            "3",
            "--scenes",
            "1",
            "--json",
        ],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["images"] == 1 and (out / "images/000000.png").is_file()
    for args, msg in [
        (["--coco-dataset", str(out), "--layout", "ring"], "--coco-dataset needs --random N"),
        (["--coco-dataset", str(out), "-o", "x.mcap", "--random", "3"], "give exactly one of -o"),
    ]:
        r = subprocess.run([ECGRASP, "simulate", *args], capture_output=True, text=True)
        assert r.returncode == 2 and msg in r.stderr and "Traceback" not in r.stderr
