"""Fine-tune the COCO SSDLite-MobileNetV2 on a COCO-format dataset with a new class list.

What is trained (TF-OD's SSD recipe, reduced to what a CPU can do):

- initialisation: backbone, extra layers and box heads from the COCO weights; the class heads get
  a new output per class of the new list: a class that COCO has (``cup``) starts from its COCO
  rows, a new one (``box``) from zero weights and the bias ``log(0.01 / 0.99)`` (prior 1 %, as
  RetinaNet's focal-loss init), the background from COCO's background rows;
- matching: each anchor goes to the ground-truth box it overlaps most if IoU ≥ 0.5, and each
  box also takes its best anchor (TF-OD ``ArgMaxMatcher``, ``force_match_for_each_row``);
- loss: smooth-L1 on the box encodings of positive anchors (``box_coder.encode``) + sigmoid
  cross-entropy on all ``C + 1`` columns with one-hot targets (background column for the
  negatives), negatives limited by hard-example mining to 3 per positive; normalised by the
  positive count (Liu et al. 2016, eq. 1);
- augmentation for tabletop images: random crop keeping at least 30 % of each kept box's area
  (objects at the table's edge), horizontal flip, brightness / contrast / saturation jitter (room
  lighting), before the same 300x300 resize as inference;
- by default the MobileNetV2 backbone is frozen (``freeze_backbone``): a few hundred images do
  not re-learn its features, and a step costs one forward of it.

At the end, mAP@0.5 on the validation split (:func:`ecgrasp.detect.metrics.average_precision`).
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from ecgrasp.errors import ConfigError


@dataclass(frozen=True)
class TrainParams:
    """Fine-tuning options.

    Attributes
    ----------
    steps : int
        Optimiser steps.
    batch_size : int
    learning_rate : float
        Adam step size.
    freeze_backbone : bool
        Train only the extra layers and the heads.
    val_fraction : float
        Share of the images held out for the final mAP (at least one image when the dataset has
        more than one).
    augment : bool
    seed : int
        Seeds the split, the batches and the augmentation.
    """

    steps: int = 300
    batch_size: int = 8
    learning_rate: float = 1e-3
    freeze_backbone: bool = True
    val_fraction: float = 0.2
    augment: bool = True
    seed: int = 0


_PRIOR_BIAS = math.log(0.01 / 0.99)


def init_class_head(
    coco_state: dict[str, Any], coco_names: Sequence[str], classes: Sequence[str]
) -> dict[str, Any]:
    """COCO weights with class heads re-sized for ``classes`` (see module docstring).

    Returns the state dict of an ``SSDLiteMobileNetV2(num_classes=len(classes))``.
    """
    import torch

    from ecgrasp.detect.mobilenet_ssdlite import ANCHORS_PER_LOCATION

    c_old = len(coco_names)
    c_new = len(classes) + 1
    index = {n: i for i, n in enumerate(coco_names) if i > 0 and n != "???"}
    src = [0] + [index.get(n, -1) for n in classes]
    out = dict(coco_state)
    for k, a in enumerate(ANCHORS_PER_LOCATION):
        wk, bk = f"class_heads.{k}.pointwise.weight", f"class_heads.{k}.pointwise.bias"
        w_old, b_old = coco_state[wk], coco_state[bk]
        w = torch.zeros((a * c_new, *w_old.shape[1:]), dtype=w_old.dtype)
        b = torch.full((a * c_new,), _PRIOR_BIAS, dtype=b_old.dtype)
        for j in range(a):
            for c, s in enumerate(src):
                if s >= 0:
                    w[j * c_new + c] = w_old[j * c_old + s]
                    b[j * c_new + c] = b_old[j * c_old + s]
        out[wk], out[bk] = w, b
    return out


def match_anchors(
    anchors_yxyx: np.ndarray, boxes_yxyx: np.ndarray, *, iou_threshold: float = 0.5
) -> np.ndarray:
    """Index of the matched ground-truth box per anchor, -1 for background.

    Parameters
    ----------
    anchors_yxyx : ndarray, (A, 4)
    boxes_yxyx : ndarray, (M, 4)
        Normalised ``(ymin, xmin, ymax, xmax)``.
    """
    a = np.asarray(anchors_yxyx, np.float64)
    b = np.asarray(boxes_yxyx, np.float64).reshape(-1, 4)
    if len(b) == 0:
        return np.full(len(a), -1, np.int64)
    iy = np.clip(
        np.minimum(a[:, None, 2], b[None, :, 2]) - np.maximum(a[:, None, 0], b[None, :, 0]), 0, None
    )
    ix = np.clip(
        np.minimum(a[:, None, 3], b[None, :, 3]) - np.maximum(a[:, None, 1], b[None, :, 1]), 0, None
    )
    inter = iy * ix
    area_a = (a[:, 2] - a[:, 0]) * (a[:, 3] - a[:, 1])
    area_b = (b[:, 2] - b[:, 0]) * (b[:, 3] - b[:, 1])
    iou = inter / (area_a[:, None] + area_b[None, :] - inter)
    best = iou.argmax(axis=1)
    match = np.where(iou[np.arange(len(a)), best] >= iou_threshold, best, -1)
    match[iou.argmax(axis=0)] = np.arange(len(b))  # every box gets its best anchor
    return match


def augment_sample(
    image_rgb: np.ndarray,
    boxes_xyxy_px: np.ndarray,
    labels: Sequence[str],
    rng: np.random.Generator,
) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Random crop, flip and colour jitter of one image and its boxes (see module docstring)."""
    img = image_rgb
    boxes = np.asarray(boxes_xyxy_px, np.float64).reshape(-1, 4).copy()
    labels = list(labels)
    h, w = img.shape[:2]
    if rng.random() < 0.5:
        s = rng.uniform(0.6, 1.0)
        cw, ch = int(w * s), int(h * rng.uniform(max(0.6, s - 0.2), min(1.0, s + 0.2)))
        x0, y0 = int(rng.integers(0, w - cw + 1)), int(rng.integers(0, h - ch + 1))
        clipped = boxes.copy()
        clipped[:, [0, 2]] = np.clip(boxes[:, [0, 2]] - x0, 0, cw)
        clipped[:, [1, 3]] = np.clip(boxes[:, [1, 3]] - y0, 0, ch)
        area = (boxes[:, 2] - boxes[:, 0]) * (boxes[:, 3] - boxes[:, 1])
        kept = (clipped[:, 2] - clipped[:, 0]) * (clipped[:, 3] - clipped[:, 1])
        ok = kept >= 0.3 * np.maximum(area, 1e-9)
        img = img[y0 : y0 + ch, x0 : x0 + cw]
        boxes = clipped[ok]
        labels = [lb for lb, k in zip(labels, ok, strict=True) if k]
        h, w = ch, cw
    if rng.random() < 0.5:
        img = img[:, ::-1]
        boxes = np.stack([w - boxes[:, 2], boxes[:, 1], w - boxes[:, 0], boxes[:, 3]], 1)
    f = img.astype(np.float32)
    f = f * rng.uniform(0.75, 1.25) + rng.uniform(-20, 20)  # contrast, brightness
    grey = f.mean(axis=2, keepdims=True)
    f = grey + (f - grey) * rng.uniform(0.7, 1.3)  # saturation
    return np.clip(f, 0, 255).astype(np.uint8), boxes.reshape(-1, 4), labels


def ssd_loss(
    codes: Any, logits: Any, target_codes: Any, target_classes: Any, *, neg_per_pos: int = 3
) -> tuple[Any, dict[str, float]]:
    """SSD loss of a batch (see module docstring).

    Parameters
    ----------
    codes : tensor, (B, A, 4); logits : tensor, (B, A, C + 1)
    target_codes : tensor, (B, A, 4)
        Encodings of the matched boxes (ignored for negatives).
    target_classes : tensor, (B, A) int64
        Class index of the matched box, 0 for background.
    """
    from torch.nn import functional as F  # noqa: N812

    pos = target_classes > 0
    n_pos = pos.sum().clamp(min=1).to(codes.dtype)
    onehot = F.one_hot(target_classes, logits.shape[-1]).to(logits.dtype)
    cls_loss = F.binary_cross_entropy_with_logits(logits, onehot, reduction="none").sum(-1)
    # hard negatives: per image the neg_per_pos * positives highest-loss background anchors
    neg_loss = cls_loss.detach().masked_fill(pos, -1.0)
    k = (pos.sum(dim=1, keepdim=True) * neg_per_pos).clamp(min=neg_per_pos)
    rank = neg_loss.argsort(dim=1, descending=True).argsort(dim=1)
    neg = (rank < k) & ~pos
    loss_cls = (cls_loss * (pos | neg)).sum() / n_pos
    loss_loc = F.smooth_l1_loss(codes[pos], target_codes[pos], reduction="sum") / n_pos
    total = loss_cls + loss_loc
    parts = {"loss": total.item(), "cls": loss_cls.item(), "loc": loss_loc.item()}
    return total, parts


def _split(n: int, frac: float, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    order = rng.permutation(n)
    n_val = 0 if n < 2 else max(1, round(n * frac))
    return order[n_val:], order[:n_val]


def train_detector(
    dataset_path: str | os.PathLike,
    output: str | os.PathLike,
    *,
    classes: Sequence[str] | None = None,
    base_weights: str | os.PathLike | None = None,
    params: TrainParams | None = None,
    overwrite: bool = False,
    on_step: Callable[[int, int, dict[str, float]], None] | None = None,
) -> dict[str, Any]:
    """Fine-tune and write a weights file ``detect --weights`` reads.

    Parameters
    ----------
    dataset_path : path-like
        COCO-format dataset folder (:func:`ecgrasp.detect.dataset.read_coco_dataset`).
    output : path-like
        Weights file to write.
    classes : sequence of str, optional
        The new class list (default: the dataset's categories in id order). Annotations of
        other categories are ignored.
    base_weights : path-like, optional
        Weights to start from (default: the shipped COCO weights).
    params : TrainParams, optional
    on_step : callable, optional
        ``on_step(step, steps, losses)`` after every step (progress display).

    Returns
    -------
    dict
        ``output``, ``sha256``, ``classes``, ``losses`` (per step), ``val_images``, ``map50``
        (mAP@0.5 and AP per class on the validation split; on the training images when the
        dataset has a single image).
    """
    import torch

    from ecgrasp.detect.anchors import ssd_anchors
    from ecgrasp.detect.box_coder import encode
    from ecgrasp.detect.checkpoint import load_checkpoint, save_checkpoint
    from ecgrasp.detect.dataset import read_coco_dataset
    from ecgrasp.detect.detector import Detector, preprocess
    from ecgrasp.detect.labels import coco_id
    from ecgrasp.detect.metrics import average_precision
    from ecgrasp.detect.mobilenet_ssdlite import SSDLiteMobileNetV2
    from ecgrasp.io.atomic import check_output_path

    p = params or TrainParams()
    if p.steps < 1 or p.batch_size < 1:
        raise ConfigError("steps and batch size must be at least 1")
    check_output_path(output, overwrite=overwrite)
    ds = read_coco_dataset(dataset_path)
    names = list(classes) if classes else list(ds.categories)
    if len(set(names)) != len(names):
        raise ConfigError(f"class list {names} names a class twice")
    samples = [s for s in ds.samples]
    if not samples:
        raise ConfigError(f"dataset {ds.root} has no images")
    base = load_checkpoint(base_weights)
    state = init_class_head(base.state_dict, base.class_names, names)
    net = SSDLiteMobileNetV2(num_classes=len(names))
    net.load_state_dict(state)
    rng = np.random.default_rng(p.seed)
    torch.manual_seed(p.seed)
    train_idx, val_idx = _split(len(samples), p.val_fraction, rng)
    anchors = ssd_anchors()
    anchors_t = torch.from_numpy(anchors)
    class_index = {n: i + 1 for i, n in enumerate(names)}
    backbone = [net.conv0, net.blocks, net.conv1]
    if p.freeze_backbone:
        for m in backbone:
            for q in m.parameters():
                q.requires_grad_(False)
    trainable = [q for q in net.parameters() if q.requires_grad]
    opt = torch.optim.Adam(trainable, lr=p.learning_rate)
    cache: dict[int, np.ndarray] = {}

    def image(i: int) -> np.ndarray:
        if i not in cache:
            import cv2

            im = cv2.imread(str(samples[i].image_path), cv2.IMREAD_COLOR)
            if im is None:
                raise ConfigError(f"cannot read image {samples[i].image_path}")
            cache[i] = cv2.cvtColor(im, cv2.COLOR_BGR2RGB)
        return cache[i]

    losses: list[dict[str, float]] = []
    net.train()
    for step in range(p.steps):
        idx = rng.choice(train_idx, size=p.batch_size, replace=len(train_idx) < p.batch_size)
        imgs, t_codes, t_cls = [], [], []
        for i in idx:
            s = samples[int(i)]
            keep = [k for k, lb in enumerate(s.labels) if lb in class_index]
            im, bx, lb = image(int(i)), s.boxes_xyxy_px[keep], [s.labels[k] for k in keep]
            if p.augment:
                im, bx, lb = augment_sample(im, bx, lb, rng)
            h, w = im.shape[:2]
            yxyx = np.stack([bx[:, 1] / h, bx[:, 0] / w, bx[:, 3] / h, bx[:, 2] / w], 1).reshape(
                -1, 4
            )
            match = match_anchors(anchors, yxyx)
            cls = np.where(match >= 0, [class_index[lb[m]] if m >= 0 else 0 for m in match], 0)
            matched = (
                yxyx[np.maximum(match, 0)]
                if len(yxyx)
                else np.tile([0, 0, 1, 1.0], (len(anchors), 1))
            )
            imgs.append(im)
            t_codes.append(encode(torch.from_numpy(matched.astype(np.float32)), anchors_t))
            t_cls.append(torch.from_numpy(cls.astype(np.int64)))
        x = torch.from_numpy(preprocess(imgs))
        if p.freeze_backbone:
            for m in backbone:
                m.eval()  # no batch norm here, but keep the frozen part in inference mode
        codes, logits = net(x)
        loss, parts = ssd_loss(codes, logits, torch.stack(t_codes), torch.stack(t_cls))
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(parts)
        if on_step is not None:
            on_step(step + 1, p.steps, parts)
    net.eval()
    coco_ids = [0] + [coco_id(n) for n in names]
    sd = {k: v.detach().clone() for k, v in net.state_dict().items()}
    source = {
        "trained_from": str(base.path),
        "trained_from_sha256": base.sha256,
        "dataset": str(ds.root),
        "params": asdict(p),
        "final_loss": losses[-1]["loss"],
    }
    # evaluate with a Detector built from the trained weights (score >= 0.05 for the PR curve)
    from ecgrasp.detect.checkpoint import Checkpoint

    det = Detector.from_checkpoint(
        Checkpoint(
            class_names=["background", *names], coco_ids=coco_ids, state_dict=sd, source=source
        ),
        backend="torch",
    )
    eval_idx = val_idx if len(val_idx) else train_idx
    preds, gts = [], []
    for i in eval_idx:
        s = samples[int(i)]
        d = det.detect(image(int(i)), score_threshold=0.05)
        preds.append((d.boxes_xyxy_px, d.labels, d.scores))
        keep = [k for k, lb in enumerate(s.labels) if lb in class_index]
        gts.append((s.boxes_xyxy_px[keep], np.array([s.labels[k] for k in keep], dtype=str)))
    ap = average_precision(preds, gts, iou_threshold=0.5)
    source["map50"] = ap
    sha = save_checkpoint(
        output,
        state_dict=sd,
        class_names=["background", *names],
        coco_ids=coco_ids,
        source=source,
        half_min_numel=None,
        overwrite=overwrite,
    )
    return {
        "output": str(output),
        "sha256": sha,
        "classes": names,
        "train_images": len(train_idx),
        "val_images": len(val_idx),
        "losses": [round(x["loss"], 5) for x in losses],
        "map50": ap,
    }
