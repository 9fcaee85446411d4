"""Box coder: round trip and the 10, 10, 5, 5 scales."""

from __future__ import annotations

import numpy as np
import torch

from ecgrasp.detect.box_coder import decode, encode


def test_zero_code_decodes_to_the_anchor():
    anchors = torch.tensor([[0.1, 0.2, 0.5, 0.4], [0.0, 0.0, 1.0, 1.0]])
    np.testing.assert_allclose(
        decode(torch.zeros(2, 4), anchors).numpy(), anchors.numpy(), atol=1e-7
    )


def test_scale_factors():
    anchor = torch.tensor([[0.4, 0.4, 0.6, 0.6]])  # centre 0.5, size 0.2
    out = decode(torch.tensor([[10.0, 0.0, 5.0, 0.0]]), anchor)[0].numpy()
    # ty = 10 -> centre moves by one anchor height; th = 5 -> height * e
    yc, h = (out[0] + out[2]) / 2, out[2] - out[0]
    assert abs(yc - 0.7) < 1e-6 and abs(h - 0.2 * np.e) < 1e-6


def test_encode_decode_round_trip():
    rng = np.random.default_rng(0)
    a = rng.uniform(0, 0.5, (50, 2))
    anchors = torch.tensor(np.concatenate([a, a + rng.uniform(0.05, 0.5, (50, 2))], 1))
    b = rng.uniform(0, 0.5, (50, 2))
    boxes = torch.tensor(np.concatenate([b, b + rng.uniform(0.05, 0.5, (50, 2))], 1))
    back = decode(encode(boxes, anchors), anchors)
    np.testing.assert_allclose(back.numpy(), boxes.numpy(), atol=1e-6)
