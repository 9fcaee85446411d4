"""The 1917 SSD anchors of TF-OD's ``ssd_anchor_generator`` for ``ssdlite_mobilenet_v2_coco``.

Reproduces ``anchor_generators/multiple_grid_anchor_generator.create_ssd_anchors`` with the
model's configuration: 6 layers on 19, 10, 5, 3, 2, 1 cell grids, scales linearly spaced from
0.2 to 0.95 (Liu et al. 2016, eq. 4), aspect ratios 1, 2, 1/2, 3, 0.3333 plus one box of scale
``sqrt(s_k s_{k+1})`` and ratio 1 per cell, and on the lowest layer the reduced set
``(0.1, 1), (s_0, 2), (s_0, 1/2)``. Anchors are in normalised image coordinates, ordered by grid
row, grid column, then box (the order of the box predictor's reshaped outputs).
"""

from __future__ import annotations

import itertools

import numpy as np

FEATURE_MAP_SIZES: tuple[int, ...] = (19, 10, 5, 3, 2, 1)
MIN_SCALE = 0.2
MAX_SCALE = 0.95
# As written in the model's pipeline.config (0.3333, not 1/3).
ASPECT_RATIOS: tuple[float, ...] = (1.0, 2.0, 0.5, 3.0, 0.3333)
INTERPOLATED_SCALE_ASPECT_RATIO = 1.0


def box_specs(
    *,
    num_layers: int = len(FEATURE_MAP_SIZES),
    min_scale: float = MIN_SCALE,
    max_scale: float = MAX_SCALE,
    aspect_ratios: tuple[float, ...] = ASPECT_RATIOS,
    reduce_boxes_in_lowest_layer: bool = True,
) -> list[list[tuple[float, float]]]:
    """Per layer, the (scale, aspect ratio) of each anchor of a cell."""
    scales = [min_scale + (max_scale - min_scale) * i / (num_layers - 1) for i in range(num_layers)]
    scales.append(1.0)
    specs: list[list[tuple[float, float]]] = []
    for layer, (scale, scale_next) in enumerate(itertools.pairwise(scales)):
        if layer == 0 and reduce_boxes_in_lowest_layer:
            specs.append([(0.1, 1.0), (scale, 2.0), (scale, 0.5)])
            continue
        layer_specs = [(scale, ar) for ar in aspect_ratios]
        layer_specs.append((float(np.sqrt(scale * scale_next)), INTERPOLATED_SCALE_ASPECT_RATIO))
        specs.append(layer_specs)
    return specs


def ssd_anchors(feature_map_sizes: tuple[int, ...] = FEATURE_MAP_SIZES) -> np.ndarray:
    """The SSD anchors as boxes.

    Returns
    -------
    ndarray, (A, 4) float32
        ``(ymin, xmin, ymax, xmax)`` in [0, 1] image coordinates (they may leave [0, 1] slightly:
        TF-OD does not clip them); A = 1917 for the default grids.
    """
    out = []
    for size, specs in zip(
        feature_map_sizes, box_specs(num_layers=len(feature_map_sizes)), strict=True
    ):
        scales = np.array([s for s, _ in specs], dtype=np.float32)
        ratios = np.sqrt(np.array([a for _, a in specs], dtype=np.float32))
        heights = scales / ratios
        widths = scales * ratios
        stride = np.float32(1.0 / size)
        centers = np.arange(size, dtype=np.float32) * stride + np.float32(0.5) * stride
        cy = np.broadcast_to(centers[:, None, None], (size, size, len(specs)))
        cx = np.broadcast_to(centers[None, :, None], (size, size, len(specs)))
        h = np.broadcast_to(heights[None, None, :], (size, size, len(specs)))
        w = np.broadcast_to(widths[None, None, :], (size, size, len(specs)))
        boxes = np.stack([cy - h / 2, cx - w / 2, cy + h / 2, cx + w / 2], axis=-1)
        out.append(boxes.reshape(-1, 4))
    return np.concatenate(out).astype(np.float32)
