"""Naming benchmark: detections name the objects the geometry finds, and never change them.

Simulated scenes of 8 objects with 1-3 cm gaps (``random_layout``, colour on) get COCO-style
boxes: the true boxes (each visible object of a COCO class: its instance mask's bounding box,
every side jittered by a seeded N(0, 5 %) of the box's size, score 0.5-0.95) and false ones
like those the COCO detector gives on cluttered tables: a box over the whole table ("dining
table"), two boxes over groups of 2-4 neighbouring objects ("laptop", "tv"), one on the bare
table ("cup"), and a true object's box with a class of the wrong size ("laptop" on a small
object).

Measured:

- geometry unchanged: the label image with the boxes equals the one without, per scene;
- objects found as one each (no merge, split, miss; ``bench_perception.evaluate_scene``) and
  phantoms, with the boxes;
- true boxes naming their object (the cluster whose majority truth is the box's object),
  false boxes naming anything (must be 0), the reasons of the dropped ones;
- the target by label: the highest-scoring object named like the scene's target (what
  ``--target LABEL`` picks) is the true target;
- the IoU of each box with its best candidate's bounding box (true vs false), to set
  ``SegmentParams.name_min_iou``.

Usage: .venv/bin/python bench/bench_naming.py [--scenes 50] [--first-seed 0]
(scenes 0-49 tuned the thresholds; ``--first-seed 150`` is the held-out set)
Writes bench/results/naming_seeds<first>.json.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import Counter
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from bench_perception import evaluate_scene, ours  # noqa: E402

from ecgrasp.segment.segmenter import segment_frame  # noqa: E402
from ecgrasp.simulate.scene import CATALOGUE  # noqa: E402


def _bbox(mask):
    ys, xs = np.nonzero(mask)
    return np.array([xs.min(), ys.min(), xs.max() + 1, ys.max() + 1], float)


def make_boxes(scene, frame, rng):
    """(boxes (D, 4), labels (D,), scores (D,), truth (D,) object id, 0 (or -id on a true
    object) for a false box, kinds (D,) what each box is)."""
    inst = frame.instance_mask
    seen = np.isfinite(frame.depth_m)
    boxes, labels, scores, truth, kinds = [], [], [], [], []
    objs = []
    for o in scene.objects:
        m = (inst == o.id) & seen
        if m.sum() < 40:
            continue
        objs.append(o)
        coco = CATALOGUE[o.label].coco_name
        if coco is None:
            continue
        b = _bbox(inst == o.id)
        size = np.r_[b[2] - b[0], b[3] - b[1], b[2] - b[0], b[3] - b[1]]
        boxes.append(b + rng.normal(0, 0.05, 4) * size)
        labels.append(coco)
        scores.append(rng.uniform(0.5, 0.95))
        truth.append(o.id)
        kinds.append("true")
    # false: the whole table's objects
    boxes.append(_bbox(inst > 0))
    labels.append("dining table")
    scores.append(rng.uniform(0.3, 0.9))
    truth.append(0)
    kinds.append("table")
    # false: groups of 2-4 neighbouring objects
    centres = {o.id: np.asarray(o.center_table_m[:2]) for o in objs}
    for name in ("laptop", "tv"):
        if len(objs) < 2:
            break
        seed_obj = objs[int(rng.integers(len(objs)))]
        n = int(rng.integers(2, min(4, len(objs)) + 1))
        near = sorted(objs, key=lambda o: np.linalg.norm(centres[o.id] - centres[seed_obj.id]))
        group = np.isin(inst, [o.id for o in near[:n]])
        boxes.append(_bbox(group))
        labels.append(name)
        scores.append(rng.uniform(0.3, 0.9))
        truth.append(0)
        kinds.append(f"group of {n}")
    # false: a box on the bare table (a 40 px square with no object pixel)
    free = (inst == 0) & seen
    h, w = inst.shape
    for _ in range(200):
        x, y = int(rng.integers(0, w - 40)), int(rng.integers(0, h - 40))
        if free[y : y + 40, x : x + 40].all():
            boxes.append(np.array([x, y, x + 40, y + 40], float))
            labels.append("cup")
            scores.append(rng.uniform(0.3, 0.9))
            truth.append(0)
            kinds.append("bare table")
            break
    # false: a class of the wrong size on a true, small object
    small = [o for o in objs if max(o.size_m[:2]) < 0.1]
    if small:
        o = small[int(rng.integers(len(small)))]
        boxes.append(_bbox(inst == o.id))
        labels.append("laptop")
        scores.append(rng.uniform(0.3, 0.9))
        truth.append(-o.id)  # a false box on a true object
        kinds.append("wrong size")
    return (
        np.array(boxes, float).reshape(-1, 4),
        np.array(labels, str),
        np.array(scores, float),
        np.array(truth, int),
        kinds,
    )


def _reason_kind(reason: str) -> str:
    for key in ("already", "named", "covers", "no object", "fits no", "too large", "too small"):
        if key in reason:
            return key
    return reason


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", type=int, default=50)
    ap.add_argument("--first-seed", type=int, default=0)
    args = ap.parse_args()
    from ecgrasp.simulate import random_layout, render_frame

    rows, rows0, phantoms, phantoms0 = [], [], 0, 0
    same_labels = 0
    true_named = true_total = false_named = false_total = 0
    wrong_named = 0
    target_ok = target_total = 0
    reasons_true, reasons_false, false_named_kinds = Counter(), Counter(), Counter()
    iou_true, iou_false = [], []
    naming_ms = []
    for seed in range(args.first_seed, args.first_seed + args.scenes):
        sc = random_layout(8, rng=seed, gap_range_m=(0.01, 0.03))
        f = render_frame(sc, rng=seed)
        kw = {"T_base_from_camera": f.T_base_from_camera, "rng": seed, "rgb": f.color_rgb}
        res0, tab0 = ours(f.depth_m, f.intrinsics, f.T_base_from_camera, rng=seed, rgb=f.color_rgb)
        boxes, labels, scores, truth, kinds = make_boxes(sc, f, np.random.default_rng(seed))
        res = segment_frame(
            f.depth_m, f.intrinsics, boxes_xyxy_px=boxes, box_labels=labels, box_scores=scores, **kw
        )
        naming_ms.append(res.timings_ms["detected"])
        same_labels += int(np.array_equal(res.labels, res0.labels))
        from ecgrasp.stages.fit import fit_objects

        tab = fit_objects(
            res.points_table_m,
            res.point_object_id,
            {"id": res.ids, "label": res.object_labels, "source": res.sources, "score": res.scores},
            T_base_from_table=res.T_base_from_table,
            noise_sigma_m=res.plane_rms_m,
        )
        r, p = evaluate_scene(sc, f, res, tab)
        rows += r
        phantoms += p
        r0, p0 = evaluate_scene(sc, f, res0, tab0)
        rows0 += r0
        phantoms0 += p0
        inst = f.instance_mask
        nm = res.naming
        for i, t in enumerate(truth.tolist()):
            k = int(nm.detection_object_id[i])
            kind = _reason_kind(str(nm.detection_reason[i]))
            iou = float(nm.detection_iou[i])
            if t > 0:
                true_total += 1
                reasons_true[kind] += 1
                if np.isfinite(iou):
                    iou_true.append(iou)
                if k > 0:
                    b = np.bincount(inst[res.labels == k])
                    if int(b.argmax()) == t:
                        true_named += 1
                    else:
                        wrong_named += 1
            else:
                false_total += 1
                reasons_false[kind] += 1
                if np.isfinite(iou):
                    iou_false.append(iou)
                false_named += int(k > 0)
                if k > 0:
                    false_named_kinds[kinds[i]] += 1
        # --target LABEL: the highest-scoring object of the target's class
        coco = CATALOGUE[sc.target.label].coco_name
        if coco is not None and (inst == sc.target_id).sum() >= 40:
            target_total += 1
            sel = np.flatnonzero(res.object_labels == coco)
            if len(sel):
                k = int(res.ids[sel[np.argmax(res.scores[sel])]])
                b = np.bincount(inst[res.labels == k])
                target_ok += int(b.argmax() == sc.target_id)

    def found_rate(rs):
        return sum(r["outcome"] == "found" for r in rs) / max(len(rs), 1)

    def pct(v):
        return {q: round(float(np.percentile(v, q)), 3) for q in (0, 1, 5, 50, 95, 99, 100)}

    out = {
        "scenes": [args.first_seed, args.first_seed + args.scenes - 1],
        "geometry_unchanged_scenes": same_labels,
        "found_rate_with_boxes": round(found_rate(rows), 4),
        "found_rate_no_detect": round(found_rate(rows0), 4),
        "objects": len(rows),
        "phantoms_with_boxes": phantoms,
        "phantoms_no_detect": phantoms0,
        "true_boxes": true_total,
        "true_boxes_naming_their_object": true_named,
        "true_boxes_naming_another_object": wrong_named,
        "true_box_reasons": dict(reasons_true),
        "false_boxes": false_total,
        "false_boxes_naming_an_object": false_named,
        "false_box_reasons": dict(reasons_false),
        "false_boxes_naming_an_object_by_kind": dict(false_named_kinds),
        "target_by_label_correct": [target_ok, target_total],
        "iou_true_percentiles": pct(iou_true) if iou_true else None,
        "iou_false_percentiles": pct(iou_false) if iou_false else None,
        "iou_false_above_0.5": int(np.sum(np.array(iou_false) >= 0.5)),
        "naming_ms_median": round(float(np.median(naming_ms)), 3),
    }
    print(json.dumps(out, indent=1))
    res_dir = ROOT / "bench" / "results"
    res_dir.mkdir(exist_ok=True)
    (res_dir / f"naming_seeds{args.first_seed}.json").write_text(json.dumps(out, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
