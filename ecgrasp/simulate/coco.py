"""Export rendered random scenes as a COCO detection dataset (for fine-tuning the detector).

Layout of the output directory::

    DIR/annotations.json      COCO "instances" format
    DIR/images/000000.png     colour images (RGB PNG), one per scene

Categories are the simulator's classes (:data:`~ecgrasp.simulate.scene.CATALOGUE`, ids 1..K in
catalogue order), each with an extra ``coco_name`` (the COCO category a COCO-trained detector
would call it, or null). Each annotation's ``bbox`` [x, y, w, h] (pixels, x/y of the top-left
pixel corner) and ``area`` come from the instance mask; ``segmentation`` is the uncompressed
RLE of the mask (column-major counts, starting with background). Objects with fewer than
``min_pixels`` visible pixels are left out.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from ecgrasp.errors import ArtifactError, ConfigError
from ecgrasp.simulate.scene import CATALOGUE
from ecgrasp.stats import sorted_unique


def mask_to_rle(mask: np.ndarray) -> dict[str, Any]:
    """Uncompressed COCO RLE of a boolean (H, W) mask: column-major run lengths."""
    flat = np.asarray(mask, dtype=bool).ravel(order="F")
    change = np.flatnonzero(np.diff(flat.astype(np.int8))) + 1
    bounds = np.concatenate([[0], change, [flat.size]])
    counts = np.diff(bounds).tolist()
    if flat.size and flat[0]:
        counts = [0, *counts]
    return {"counts": counts, "size": [int(mask.shape[0]), int(mask.shape[1])]}


def mask_annotations(instance_mask: np.ndarray, *, min_pixels: int = 20) -> list[dict[str, Any]]:
    """Per object id in an (H, W) uint16 mask: ``id``, ``bbox`` [x, y, w, h], ``area``, ``rle``."""
    out = []
    for oid in sorted_unique(instance_mask):
        if oid == 0:
            continue
        m = instance_mask == oid
        area = int(m.sum())
        if area < min_pixels:
            continue
        ys, xs = np.nonzero(m)
        x0, y0 = int(xs.min()), int(ys.min())
        bbox = [x0, y0, int(xs.max()) - x0 + 1, int(ys.max()) - y0 + 1]
        out.append({"id": int(oid), "bbox": bbox, "area": area, "rle": mask_to_rle(m)})
    return out


def export_coco(
    out_dir: str | os.PathLike,
    *,
    n_objects: int,
    scenes: int,
    seed: int = 0,
    resolution: str = "sd",
    min_pixels: int = 20,
    overwrite: bool = False,
    on_scene: Callable[[int], None] | None = None,
) -> dict[str, Any]:
    """Render ``scenes`` random layouts of ``n_objects`` and write a COCO dataset to ``out_dir``.

    Scene i is ``random_layout(n_objects, rng=np.random.default_rng([seed, i]))`` with one noisy
    frame (noise seeded by ``[seed, i, 1]``). The directory appears atomically (written under a
    temporary name, then renamed).

    Returns
    -------
    dict
        ``path``, ``images``, ``annotations``, ``categories`` (name → count), ``timings_ms``.

    Raises
    ------
    ArtifactError
        ``out_dir`` exists (without ``overwrite``; and never unless it holds an
        ``annotations.json``), or its parent does not exist.
    ConfigError
        ``scenes`` < 1.
    """
    import cv2

    from ecgrasp.simulate.layouts import random_layout
    from ecgrasp.simulate.render import cast_view, render_frame

    if scenes < 1:
        raise ConfigError(f"scenes must be at least 1, got {scenes}")
    target = Path(out_dir)
    if target.exists():
        if not overwrite:
            raise ArtifactError(f"output {target} already exists; pass --overwrite to replace it")
        if not target.is_dir() or not (target / "annotations.json").is_file():
            raise ArtifactError(
                f"{target} exists and is not a COCO dataset written by ecgrasp (no "
                "annotations.json); refusing to replace it"
            )
    parent = target.parent if str(target.parent) else Path(".")
    if not parent.is_dir():
        raise ArtifactError(f"output directory {parent} does not exist; create it first")
    labels = list(CATALOGUE)
    cat_id = {lab: k + 1 for k, lab in enumerate(labels)}
    categories = [
        {"id": cat_id[lab], "name": lab, "supercategory": "object", "coco_name": c.coco_name}
        for lab, c in CATALOGUE.items()
    ]
    images, annotations = [], []
    counts: dict[str, int] = {}
    t_start = time.perf_counter()
    tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".part", dir=parent))
    try:
        (tmp / "images").mkdir()
        for i in range(scenes):
            scene = random_layout(n_objects, rng=np.random.default_rng([seed, i]))
            view = cast_view(scene, resolution=resolution)
            frame = render_frame(scene, view=view, rng=np.random.default_rng([seed, i, 1]))
            name = f"images/{i:06d}.png"
            if not cv2.imwrite(str(tmp / name), frame.color_rgb[..., ::-1]):
                raise ArtifactError(f"could not write {tmp / name}")
            h, w = frame.instance_mask.shape
            images.append({"id": i + 1, "file_name": name, "width": w, "height": h})
            for a in mask_annotations(frame.instance_mask, min_pixels=min_pixels):
                label = scene.objects[a["id"] - 1].label
                counts[label] = counts.get(label, 0) + 1
                annotations.append(
                    {
                        "id": len(annotations) + 1,
                        "image_id": i + 1,
                        "category_id": cat_id[label],
                        "bbox": a["bbox"],
                        "area": a["area"],
                        "iscrowd": 0,
                        "segmentation": a["rle"],
                        "is_target": a["id"] == scene.target_id,
                    }
                )
            if on_scene is not None:
                on_scene(i)
        doc = {
            "info": {
                "description": f"ecgrasp simulate: {scenes} random scenes of {n_objects} objects",
                "seed": seed,
                "resolution": resolution,
            },
            "images": images,
            "annotations": annotations,
            "categories": categories,
        }
        (tmp / "annotations.json").write_text(json.dumps(doc, separators=(",", ":")))
        os.chmod(tmp, 0o755)
        if target.exists():
            shutil.rmtree(target)
        os.replace(tmp, target)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return {
        "path": os.fspath(target),
        "images": len(images),
        "annotations": len(annotations),
        "categories": counts,
        "timings_ms": {"total": (time.perf_counter() - t_start) * 1000.0},
    }
