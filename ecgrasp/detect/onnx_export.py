"""Export the detector to ONNX and run it with OpenCV's ``cv2.dnn``.

The exported graph is :class:`~ecgrasp.detect.mobilenet_ssdlite.DecodedSSD`: input ``image``
float32 (1, 3, 300, 300) RGB in [-1, 1]; outputs ``boxes`` (1, 1917, 4) normalised
``(ymin, xmin, ymax, xmax)`` and ``scores`` (1, 1917, C + 1) after the sigmoid — the same
interface as the reference model in ``reference/detector``. The export uses torch's
TorchScript-based exporter (``dynamo=False``), which needs no extra package; opset 13.
"""

from __future__ import annotations

import io
import os
from pathlib import Path
from typing import Any

from ecgrasp.errors import DetectorError

OPSET = 13


def onnx_bytes(model: Any) -> bytes:
    """The ONNX serialisation of a :class:`DecodedSSD` (fixed batch 1, 300x300 input)."""
    import warnings

    import torch

    buf = io.BytesIO()
    x = torch.zeros(1, 3, 300, 300)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            torch.onnx.export(
                model.eval(),
                (x,),
                buf,
                input_names=["image"],
                output_names=["boxes", "scores"],
                opset_version=OPSET,
                dynamo=False,
            )
        except Exception as err:
            raise DetectorError(f"ONNX export failed: {type(err).__name__}: {err}") from err
    return buf.getvalue()


def export_onnx(model: Any, path: str | os.PathLike, *, overwrite: bool = False) -> Path:
    """Write :func:`onnx_bytes` of ``model`` atomically to ``path``."""
    from ecgrasp.errors import ArtifactError
    from ecgrasp.io.atomic import atomic_output

    data = onnx_bytes(model)
    try:
        with atomic_output(path, overwrite=overwrite) as tmp:
            tmp.write_bytes(data)
    except ArtifactError as err:
        raise DetectorError(str(err)) from err
    return Path(path)


def load_opencv_net(data: bytes) -> Any:
    """A ``cv2.dnn`` network from ONNX bytes, on the CPU."""
    import cv2
    import numpy as np

    try:
        net = cv2.dnn.readNetFromONNX(np.frombuffer(data, dtype=np.uint8))
    except cv2.error as err:
        raise DetectorError(f"OpenCV cannot load the ONNX model: {str(err).strip()[:200]}") from err
    return net
