"""SSDLite-MobileNetV2 (TF Object Detection API ``ssdlite_mobilenet_v2_coco``) as a torch module.

The layout follows the TF-OD feature extractor ``ssd_mobilenet_v2`` (depth multiplier 1.0,
``use_depthwise=True``) and its ``ConvolutionalBoxPredictor`` with depthwise heads (SSDLite):

- MobileNetV2 up to ``Conv_1`` (1280 channels); feature maps are taken after the expansion of
  block 13 (576 channels, 19x19 at 300x300 input) and after ``Conv_1`` (10x10);
- four extra layers ``layer_19_{1,2}_Conv2d_{2..5}`` (1x1 conv, then 3x3 stride-2 depthwise + 1x1
  conv) giving 5x5x512, 3x3x256, 2x2x256, 1x1x128;
- per feature map a box head and a class head, each a 3x3 depthwise conv + ReLU6 then a 1x1 conv.

Batch norms are folded into the convolutions (the TF.js release ships them folded), so every
layer here is a ``Conv2d`` with bias. Padding reproduces TF ``SAME`` exactly: for a stride-2 conv
on an even input TF pads 0 on the top/left and 1 on the bottom/right, which a symmetric torch
padding cannot express (:class:`SamePadConv2d`).
"""

from __future__ import annotations

import torch
from torch import nn
from torch.nn import functional as F  # noqa: N812

# (expansion t, output channels, stride) of MobileNetV2's 17 inverted-residual blocks
# ("expanded_conv" .. "expanded_conv_16"), Sandler et al. 2018, table 2.
MOBILENET_V2_BLOCKS: tuple[tuple[int, int, int], ...] = (
    (1, 16, 1),
    (6, 24, 2),
    (6, 24, 1),
    (6, 32, 2),
    (6, 32, 1),
    (6, 32, 1),
    (6, 64, 2),
    (6, 64, 1),
    (6, 64, 1),
    (6, 64, 1),
    (6, 96, 1),
    (6, 96, 1),
    (6, 96, 1),
    (6, 160, 2),
    (6, 160, 1),
    (6, 160, 1),
    (6, 320, 1),
)
# Extra SSD layers after Conv_1: (1x1 bottleneck channels, output channels of the 3x3 s2 layer).
EXTRA_LAYERS: tuple[tuple[int, int], ...] = ((256, 512), (128, 256), (128, 256), (64, 128))
# Channels of the six feature maps fed to the box predictors.
FEATURE_CHANNELS: tuple[int, ...] = (576, 1280, 512, 256, 256, 128)
# Anchors per location on each feature map (3 on the reduced lowest layer, then 5 + 1).
ANCHORS_PER_LOCATION: tuple[int, ...] = (3, 6, 6, 6, 6, 6)
INPUT_SIZE = 300


def same_padding(size: int, kernel: int, stride: int) -> tuple[int, int]:
    """TF ``SAME`` padding (before, after) of one spatial axis.

    ``out = ceil(size / stride)``, ``total = max((out - 1) * stride + kernel - size, 0)``, and TF
    puts the odd pixel *after*: ``before = total // 2``.
    """
    out = -(-size // stride)
    total = max((out - 1) * stride + kernel - size, 0)
    return total // 2, total - total // 2


class SamePadConv2d(nn.Conv2d):
    """``nn.Conv2d`` with TF ``SAME`` padding computed from the input size (asymmetric if odd)."""

    def __init__(
        self, in_channels: int, out_channels: int, kernel_size: int, *, stride: int = 1, groups=1
    ) -> None:
        super().__init__(
            in_channels, out_channels, kernel_size, stride=stride, padding=0, groups=groups
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        k = self.kernel_size[0]
        s = self.stride[0]
        if k > 1:
            top, bottom = same_padding(int(x.shape[-2]), k, s)
            left, right = same_padding(int(x.shape[-1]), k, s)
            if top == left and bottom == right and top == bottom:
                return F.conv2d(x, self.weight, self.bias, s, top, 1, self.groups)
            x = F.pad(x, (left, right, top, bottom))
        return F.conv2d(x, self.weight, self.bias, s, 0, 1, self.groups)


class ConvReLU6(nn.Module):
    """A (folded-BN) convolution followed by ReLU6, or without activation if ``relu=False``."""

    def __init__(self, cin: int, cout: int, k: int, *, stride=1, groups=1, relu=True) -> None:
        super().__init__()
        self.conv = SamePadConv2d(cin, cout, k, stride=stride, groups=groups)
        self.relu = relu

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = self.conv(x)
        return F.relu6(y) if self.relu else y


class InvertedResidual(nn.Module):
    """MobileNetV2 block: 1x1 expand + ReLU6, 3x3 depthwise + ReLU6, 1x1 linear projection."""

    def __init__(self, cin: int, cout: int, *, expansion: int, stride: int) -> None:
        super().__init__()
        hidden = cin * expansion
        self.expand = ConvReLU6(cin, hidden, 1) if expansion != 1 else None
        self.depthwise = ConvReLU6(hidden, hidden, 3, stride=stride, groups=hidden)
        self.project = ConvReLU6(hidden, cout, 1, relu=False)
        self.residual = stride == 1 and cin == cout

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = self.expand(x) if self.expand is not None else x
        y = self.project(self.depthwise(y))
        return x + y if self.residual else y


class ExtraLayer(nn.Module):
    """SSD extra layer ``layer_19_1_Conv2d_k_1x1`` + ``layer_19_2_Conv2d_k_3x3_s2`` (depthwise)."""

    def __init__(self, cin: int, bottleneck: int, cout: int) -> None:
        super().__init__()
        self.pointwise_in = ConvReLU6(cin, bottleneck, 1)
        self.depthwise = ConvReLU6(bottleneck, bottleneck, 3, stride=2, groups=bottleneck)
        self.pointwise_out = ConvReLU6(bottleneck, cout, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.pointwise_out(self.depthwise(self.pointwise_in(x)))


class PredictorHead(nn.Module):
    """SSDLite head of one feature map: 3x3 depthwise + ReLU6, then a 1x1 conv with bias."""

    def __init__(self, cin: int, cout: int) -> None:
        super().__init__()
        self.depthwise = ConvReLU6(cin, cin, 3, groups=cin)
        self.pointwise = SamePadConv2d(cin, cout, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.pointwise(self.depthwise(x))


class SSDLiteMobileNetV2(nn.Module):
    """SSDLite-MobileNetV2 detector network (raw outputs: box encodings and class logits).

    Parameters
    ----------
    num_classes : int
        Number of object classes *without* the background (90 for COCO); the class head has
        ``num_classes + 1`` outputs per anchor, column 0 = background.

    Notes
    -----
    Input: float32 (B, 3, 300, 300), RGB scaled to [-1, 1] (``x / 127.5 - 1``).
    :meth:`forward` returns ``(box_encodings, class_logits)``: (B, 1917, 4) as
    (ty, tx, th, tw) relative to the anchors (see :mod:`ecgrasp.detect.box_coder`) and
    (B, 1917, num_classes + 1) logits (sigmoid, not softmax, gives the scores).
    """

    def __init__(self, num_classes: int = 90) -> None:
        super().__init__()
        self.num_classes = int(num_classes)
        self.conv0 = ConvReLU6(3, 32, 3, stride=2)
        blocks = []
        cin = 32
        for t, c, s in MOBILENET_V2_BLOCKS:
            blocks.append(InvertedResidual(cin, c, expansion=t, stride=s))
            cin = c
        self.blocks = nn.ModuleList(blocks)
        self.conv1 = ConvReLU6(320, 1280, 1)
        extras = []
        cin = 1280
        for bottleneck, cout in EXTRA_LAYERS:
            extras.append(ExtraLayer(cin, bottleneck, cout))
            cin = cout
        self.extras = nn.ModuleList(extras)
        self.box_heads = nn.ModuleList(
            PredictorHead(c, a * 4)
            for c, a in zip(FEATURE_CHANNELS, ANCHORS_PER_LOCATION, strict=True)
        )
        self.class_heads = nn.ModuleList(
            PredictorHead(c, a * (self.num_classes + 1))
            for c, a in zip(FEATURE_CHANNELS, ANCHORS_PER_LOCATION, strict=True)
        )

    def features(self, x: torch.Tensor) -> list[torch.Tensor]:
        """The six feature maps (19x19x576, 10x10x1280, 5x5x512, 3x3x256, 2x2x256, 1x1x128)."""
        x = self.conv0(x)
        feats = []
        for i, block in enumerate(self.blocks):
            if i == 13:
                # The first feature map is block 13's expansion output (TF "layer_15/expansion").
                assert block.expand is not None
                e = block.expand(x)
                feats.append(e)
                x = block.project(block.depthwise(e))
            else:
                x = block(x)
        x = self.conv1(x)
        feats.append(x)
        for extra in self.extras:
            x = extra(x)
            feats.append(x)
        return feats

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        feats = self.features(x)
        n = x.shape[0]
        boxes = []
        logits = []
        for f, bh, ch in zip(feats, self.box_heads, self.class_heads, strict=True):
            # TF is NHWC: (B, H, W, A*k) reshaped to (B, H*W*A, k) -> anchor order is y, x, a.
            boxes.append(bh(f).permute(0, 2, 3, 1).reshape(n, -1, 4))
            logits.append(ch(f).permute(0, 2, 3, 1).reshape(n, -1, self.num_classes + 1))
        return torch.cat(boxes, dim=1), torch.cat(logits, dim=1)


class DecodedSSD(nn.Module):
    """The network with its anchors: outputs decoded boxes and sigmoid scores (the ONNX graph).

    :meth:`forward` maps float32 (B, 3, 300, 300) in [-1, 1] to ``boxes`` (B, 1917, 4)
    ``(ymin, xmin, ymax, xmax)`` normalised to the input and ``scores`` (B, 1917, C + 1) after a
    sigmoid, column 0 the background: the same two outputs as the reference ONNX model.
    """

    def __init__(self, net: SSDLiteMobileNetV2, anchors_yxyx: torch.Tensor) -> None:
        super().__init__()
        self.net = net
        self.register_buffer("anchors_yxyx", anchors_yxyx.to(torch.float32), persistent=False)

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        from ecgrasp.detect.box_coder import decode

        codes, logits = self.net(x)
        return decode(codes, self.anchors_yxyx), torch.sigmoid(logits)
