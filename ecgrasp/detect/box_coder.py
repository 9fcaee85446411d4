"""SSD box coder of TF-OD (``FasterRcnnBoxCoder`` with scale factors 10, 10, 5, 5).

An encoding ``(ty, tx, th, tw)`` of a box relative to an anchor of centre ``(yc_a, xc_a)`` and
size ``(h_a, w_a)`` is ``ty = 10 (yc - yc_a) / h_a``, ``tx = 10 (xc - xc_a) / w_a``,
``th = 5 log(h / h_a)``, ``tw = 5 log(w / w_a)`` (Liu et al. 2016, eq. 2, with the variances
0.1 / 0.2 written as scale factors). Works on torch tensors, so the same code runs in the model,
in the ONNX export and in training.
"""

from __future__ import annotations

import torch

SCALE_FACTORS: tuple[float, float, float, float] = (10.0, 10.0, 5.0, 5.0)
_EPS = 1e-8  # TF-OD box_coders/faster_rcnn_box_coder.py EPSILON (avoids log(0) and /0)


def _center_size(boxes: torch.Tensor) -> tuple[torch.Tensor, ...]:
    ymin, xmin, ymax, xmax = boxes.unbind(-1)
    return (ymin + ymax) / 2, (xmin + xmax) / 2, ymax - ymin, xmax - xmin


def decode(rel_codes: torch.Tensor, anchors_yxyx: torch.Tensor) -> torch.Tensor:
    """Boxes from encodings.

    Parameters
    ----------
    rel_codes : tensor, (..., A, 4) float
        ``(ty, tx, th, tw)`` per anchor.
    anchors_yxyx : tensor, (A, 4) float
        ``(ymin, xmin, ymax, xmax)`` normalised image coordinates.

    Returns
    -------
    tensor, (..., A, 4) float
        Decoded ``(ymin, xmin, ymax, xmax)`` in normalised image coordinates.
    """
    yca, xca, ha, wa = _center_size(anchors_yxyx)
    ty, tx, th, tw = rel_codes.unbind(-1)
    sy, sx, sh, sw = SCALE_FACTORS
    h = torch.exp(th / sh) * ha
    w = torch.exp(tw / sw) * wa
    yc = ty / sy * ha + yca
    xc = tx / sx * wa + xca
    return torch.stack([yc - h / 2, xc - w / 2, yc + h / 2, xc + w / 2], dim=-1)


def encode(boxes_yxyx: torch.Tensor, anchors_yxyx: torch.Tensor) -> torch.Tensor:
    """Encodings of ``boxes_yxyx`` (..., A, 4) relative to ``anchors_yxyx`` (A, 4); see module."""
    yca, xca, ha, wa = _center_size(anchors_yxyx)
    yc, xc, h, w = _center_size(boxes_yxyx)
    ha = ha + _EPS
    wa = wa + _EPS
    h = h + _EPS
    w = w + _EPS
    sy, sx, sh, sw = SCALE_FACTORS
    return torch.stack(
        [
            (yc - yca) / ha * sy,
            (xc - xca) / wa * sx,
            torch.log(h / ha) * sh,
            torch.log(w / wa) * sw,
        ],
        dim=-1,
    )
