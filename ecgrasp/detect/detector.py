"""The object detector: weights + backend + pre/post-processing, image in, detections out.

Pre-processing is the model's training one (TF-OD ``fixed_shape_resizer``): the whole image (or
crop) resized to 300x300 without keeping the aspect ratio, bilinear (``cv2.INTER_LINEAR`` on the
uint8 image, as the reference), RGB scaled to [-1, 1]. Backends:

- ``onnxruntime`` (default): the network's ONNX export, shipped beside the weights
  (``weights/ssdlite_mobilenet_v2_coco.onnx``, made by ``ecgrasp detector export``,
  sha256-pinned), run by onnxruntime: no torch import at run time;
- ``opencv``: the same ONNX model run by ``cv2.dnn``;
- ``torch``: :class:`~ecgrasp.detect.mobilenet_ssdlite.DecodedSSD` on the CPU (the weights
  file; also what ``detector train`` evaluates with).

Both produce per-anchor boxes and scores; :func:`~ecgrasp.detect.postprocess.select_detections`
turns them into detections.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ecgrasp.errors import DetectorError

INPUT_SIZE = 300
#: ``onnxruntime`` (the default: the shipped ONNX model, no torch at run time), ``opencv``
#: (the same model in ``cv2.dnn``) and ``torch``.
BACKENDS = ("onnxruntime", "opencv", "torch")
DEFAULT_BACKEND = "onnxruntime"


@dataclass(frozen=True)
class Detections:
    """Detections in one image.

    Attributes
    ----------
    boxes_xyxy_px : ndarray, (N, 4) float32
        ``(x0, y0, x1, y1)`` in pixels of the colour image (x right, y down).
    labels : ndarray, (N,) str
        Class names (COCO names for the shipped weights, e.g. ``"cup"``).
    coco_ids : ndarray, (N,) int32
        COCO category ids (-1 for a fine-tuned class that is not in COCO).
    scores : ndarray, (N,) float32
        Sigmoid scores in [0, 1], decreasing.
    """

    boxes_xyxy_px: np.ndarray
    labels: np.ndarray
    coco_ids: np.ndarray
    scores: np.ndarray

    @classmethod
    def empty(cls) -> Detections:
        return cls(
            np.zeros((0, 4), np.float32),
            np.zeros(0, dtype="<U1"),
            np.zeros(0, np.int32),
            np.zeros(0, np.float32),
        )

    def __len__(self) -> int:
        return int(self.scores.shape[0])

    def to_table(self) -> dict[str, np.ndarray]:
        """The ``detections`` table of the detect artifact (contract item 3)."""
        return {
            "box_xyxy_px": self.boxes_xyxy_px.astype(np.float32).reshape(-1, 4),
            "label": self.labels.astype(str),
            "coco_id": self.coco_ids.astype(np.int32),
            "score": self.scores.astype(np.float32),
        }


def preprocess(images_rgb: Sequence[np.ndarray]) -> np.ndarray:
    """Network input of a batch of RGB images.

    Parameters
    ----------
    images_rgb : sequence of ndarray, (H, W, 3) uint8
        RGB images of any size.

    Returns
    -------
    ndarray, (B, 3, 300, 300) float32
        Each image resized to 300x300 (bilinear, uint8 like the reference) and mapped to
        ``x / 127.5 - 1``.
    """
    import cv2

    out = np.empty((len(images_rgb), 3, INPUT_SIZE, INPUT_SIZE), np.float32)
    for i, im in enumerate(images_rgb):
        im = np.asarray(im)
        if im.ndim != 3 or im.shape[2] != 3:
            raise DetectorError(f"image {i} has shape {im.shape}; expected (H, W, 3) RGB")
        if im.dtype != np.uint8:
            raise DetectorError(f"image {i} has dtype {im.dtype}; expected uint8 RGB")
        r = cv2.resize(im, (INPUT_SIZE, INPUT_SIZE), interpolation=cv2.INTER_LINEAR)
        out[i] = (r.astype(np.float32) / np.float32(127.5) - np.float32(1.0)).transpose(2, 0, 1)
    return out


class Detector:
    """A loaded SSDLite-MobileNetV2 detector; build it with :func:`load_detector`.

    Attributes
    ----------
    class_names : list of str
        Index k → name of class k (0 = background).
    coco_ids : list of int
        Index k → COCO id (-1 if not a COCO class).
    backend : str
        ``"onnxruntime"``, ``"opencv"`` or ``"torch"``.
    weights_path : Path
        The file the network came from (the ``.onnx`` for the ONNX backends by default).
    weights_sha256 : str
    model : torch module or None
        The :class:`~ecgrasp.detect.mobilenet_ssdlite.DecodedSSD` (``torch`` backend, or an ONNX
        backend built from a weights file); None for an ONNX file.
    """

    def __init__(
        self,
        *,
        class_names: Sequence[str],
        coco_ids: Sequence[int],
        backend: str,
        weights_path: Path | None,
        weights_sha256: str,
        raw: Any,
        model: Any = None,
    ) -> None:
        self.class_names = list(class_names)
        self.coco_ids = list(coco_ids)
        self.backend = backend
        self.weights_path = weights_path
        self.weights_sha256 = weights_sha256
        self.model = model
        self._raw = raw

    @classmethod
    def from_checkpoint(cls, checkpoint: Any, *, backend: str = "torch") -> Detector:
        """The detector of a weights file (needs torch); an ONNX backend runs its export."""
        import torch

        from ecgrasp.detect.anchors import ssd_anchors
        from ecgrasp.detect.mobilenet_ssdlite import DecodedSSD, SSDLiteMobileNetV2

        net = SSDLiteMobileNetV2(num_classes=checkpoint.num_classes)
        try:
            net.load_state_dict(checkpoint.state_dict)
        except RuntimeError as err:
            raise DetectorError(
                f"weights {checkpoint.path} do not fit SSDLiteMobileNetV2: {str(err)[:200]}"
            ) from err
        net.eval()
        # channels-last: oneDNN's depthwise convolutions run ~25 % faster in NHWC on the CPU
        model = (
            DecodedSSD(net, torch.from_numpy(ssd_anchors()))
            .eval()
            .to(memory_format=torch.channels_last)
        )
        if backend == "torch":
            raw = _torch_runner(model)
        else:
            from ecgrasp.detect.onnx_export import onnx_bytes

            raw = _onnx_runner(onnx_bytes(model), backend, len(checkpoint.class_names))
        return cls(
            class_names=checkpoint.class_names,
            coco_ids=checkpoint.coco_ids,
            backend=backend,
            weights_path=checkpoint.path,
            weights_sha256=checkpoint.sha256,
            raw=raw,
            model=model,
        )

    def class_ids_of(self, names: Sequence[str]) -> np.ndarray:
        """Class indices of ``names`` (matched case-insensitively); DetectorError naming an
        unknown one and the choices."""
        from ecgrasp.detect.labels import label_key

        # case-insensitive: --classes Cup is the class "cup"
        index = {label_key(n): i for i, n in enumerate(self.class_names) if i > 0 and n != "???"}
        ids = []
        for n in names:
            key = label_key(n)
            if key not in index:
                close = [self.class_names[i] for k, i in index.items() if key in k or k in key][:5]
                hint = f" (did you mean {', '.join(close)}?)" if close else ""
                raise DetectorError(
                    f"class {n!r} is not one the detector knows{hint}; "
                    "`ecgrasp detector info` lists them"
                )
            ids.append(index[key])
        return np.array(ids, dtype=np.int64)

    def raw(self, batch: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per-anchor output of a preprocessed batch (B, 3, 300, 300) float32.

        Returns ``boxes`` (B, 1917, 4) normalised ``(ymin, xmin, ymax, xmax)`` and ``scores``
        (B, 1917, C + 1) float32.
        """
        return self._raw(batch)

    def detect(
        self,
        image_rgb: np.ndarray,
        *,
        score_threshold: float = 0.3,
        iou_threshold: float = 0.5,
        class_ids: np.ndarray | None = None,
        crop_xyxy_px: tuple[int, int, int, int] | None = None,
    ) -> Detections:
        """Detect objects in one RGB image (or in a crop of it).

        Parameters
        ----------
        image_rgb : ndarray, (H, W, 3) uint8
        score_threshold, iou_threshold : float
            Minimum score; per-class NMS IoU.
        class_ids : ndarray of int, optional
            Keep only these class indices (see :meth:`class_ids_of`).
        crop_xyxy_px : (x0, y0, x1, y1), optional
            Run the network on this crop only (integer pixels, end exclusive); boxes are still
            returned in pixels of the whole image.
        """
        return self.detect_crops(
            image_rgb,
            [crop_xyxy_px],
            score_threshold=score_threshold,
            iou_threshold=iou_threshold,
            class_ids=class_ids,
        )[0]

    def detect_crops(
        self,
        image_rgb: np.ndarray,
        crops_xyxy_px: Sequence[tuple[int, int, int, int] | None],
        *,
        score_threshold: float = 0.3,
        iou_threshold: float = 0.5,
        class_ids: np.ndarray | None = None,
    ) -> list[Detections]:
        """:meth:`detect` on several crops of one image in one batch (``None`` = whole image)."""
        from ecgrasp.detect.postprocess import select_detections

        img = np.asarray(image_rgb)
        if img.ndim != 3 or img.shape[2] != 3 or img.dtype != np.uint8:
            raise DetectorError(
                f"colour image has shape {img.shape} dtype {img.dtype}; expected (H, W, 3) uint8"
            )
        h, w = img.shape[:2]
        boxes_list = []
        parts = []
        for c in crops_xyxy_px:
            x0, y0, x1, y1 = (0, 0, w, h) if c is None else (int(v) for v in c)
            x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, w), min(y1, h)
            if x1 - x0 < 2 or y1 - y0 < 2:
                if c is None:
                    raise DetectorError(
                        f"the colour image is {w}x{h}: too small to detect objects in "
                        "(at least 2x2 pixels)"
                    )
                raise DetectorError(f"crop {c} is empty inside the {w}x{h} image")
            boxes_list.append((x0, y0, x1, y1))
            parts.append(img[y0:y1, x0:x1])
        boxes, scores = self.raw(preprocess(parts))
        out = []
        for (x0, y0, x1, y1), b, s in zip(boxes_list, boxes, scores, strict=True):
            px, cls, sc = select_detections(
                b,
                s,
                image_width=x1 - x0,
                image_height=y1 - y0,
                score_threshold=score_threshold,
                iou_threshold=iou_threshold,
                allowed_class_ids=class_ids,
            )
            px = px + np.array([x0, y0, x0, y0], np.float32)
            out.append(self._detections(px, cls, sc))
        return out

    def _detections(self, px: np.ndarray, cls: np.ndarray, sc: np.ndarray) -> Detections:
        if len(sc) == 0:
            return Detections.empty()
        return Detections(
            boxes_xyxy_px=px.astype(np.float32),
            labels=np.array([self.class_names[c] for c in cls], dtype=str),
            coco_ids=np.array([self.coco_ids[c] for c in cls], dtype=np.int32),
            scores=sc.astype(np.float32),
        )


def _torch_runner(model: Any) -> Any:
    def raw(batch: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        import torch

        with torch.inference_mode():
            x = torch.from_numpy(np.ascontiguousarray(batch, dtype=np.float32))
            b, s = model(x.contiguous(memory_format=torch.channels_last))
        return b.numpy(), s.numpy()

    return raw


def _onnx_runner(data: bytes, backend: str, n_classes: int, num_threads: int | None = None):
    """``raw`` of an ONNX model (fixed batch 1) in onnxruntime or cv2.dnn; checks that it
    scores ``n_classes`` classes (background included)."""
    from ecgrasp.detect.onnx_export import load_onnxruntime_session, load_opencv_net

    if backend == "onnxruntime":
        sess = load_onnxruntime_session(data, num_threads=num_threads)

        def forward(x: np.ndarray) -> tuple[Any, Any]:
            return tuple(sess.run(["boxes", "scores"], {"image": x}))

    else:
        net = load_opencv_net(data)

        def forward(x: np.ndarray) -> tuple[Any, Any]:
            net.setInput(x)
            return tuple(net.forward(["boxes", "scores"]))

    def raw(batch: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        boxes, scores = [], []
        for x in batch:
            b, s = forward(np.ascontiguousarray(x[None], dtype=np.float32))
            s = np.asarray(s)
            if s.shape[-1] != n_classes:
                raise DetectorError(
                    f"the ONNX model scores {s.shape[-1] - 1} classes but its class list names "
                    f"{n_classes - 1}; export it again with `ecgrasp detector export`"
                )
            boxes.append(np.asarray(b).reshape(-1, 4))
            scores.append(s.reshape(-1, s.shape[-1]))
        return np.stack(boxes).astype(np.float32), np.stack(scores).astype(np.float32)

    return raw


def needs_torch(weights: str | os.PathLike | None, backend: str) -> bool:
    """Whether :func:`load_detector` imports torch for these arguments: the torch backend, or
    weights other than an ONNX file (the ONNX backends export them in memory, with torch)."""
    return backend == "torch" or (
        weights is not None and not str(weights).lower().endswith(".onnx")
    )


def load_detector(
    weights: str | os.PathLike | None = None,
    *,
    backend: str = DEFAULT_BACKEND,
    num_threads: int | None = None,
) -> Detector:
    """Load the detector.

    Parameters
    ----------
    weights : path-like, optional
        Default: the shipped COCO model, sha256-checked: its ONNX export
        (``weights/ssdlite_mobilenet_v2_coco.onnx``) for the ONNX backends, which then never
        import torch, the weights file for ``torch``. Else a weights file from
        ``ecgrasp detector convert`` / ``train`` (any backend: the ONNX ones export it in
        memory, with torch), or an ``.onnx`` file from ``ecgrasp detector export`` (ONNX
        backends; its class list is the ``.onnx.json`` written beside it).
    backend : {"onnxruntime", "opencv", "torch"}
    num_threads : int, optional
        CPU threads for the backend (onnxruntime's intra-op threads, ``cv2.setNumThreads``,
        ``torch.set_num_threads``).
    """
    if backend not in BACKENDS:
        raise DetectorError(f"unknown backend {backend!r}; choose one of {', '.join(BACKENDS)}")
    if num_threads is not None:
        import cv2

        cv2.setNumThreads(int(num_threads))
        if backend == "torch":
            import torch

            torch.set_num_threads(int(num_threads))
    from ecgrasp.detect.onnx_export import load_onnx_model

    is_onnx = weights is not None and str(weights).lower().endswith(".onnx")
    if is_onnx and backend == "torch":
        raise DetectorError(
            f"{weights} is an ONNX file; use it with --backend onnxruntime or opencv"
        )
    if not needs_torch(weights, backend):
        model = load_onnx_model(weights)
        return Detector(
            class_names=model.class_names,
            coco_ids=model.coco_ids,
            backend=backend,
            weights_path=model.path,
            weights_sha256=model.sha256,
            raw=_onnx_runner(model.data, backend, len(model.class_names), num_threads),
        )
    from ecgrasp.detect.checkpoint import load_checkpoint

    return Detector.from_checkpoint(load_checkpoint(weights), backend=backend)
