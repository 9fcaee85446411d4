"""Export the detector to ONNX; load an ONNX model and run it with onnxruntime or ``cv2.dnn``.

The exported graph is :class:`~ecgrasp.detect.mobilenet_ssdlite.DecodedSSD`: input ``image``
float32 (1, 3, 300, 300) RGB in [-1, 1]; outputs ``boxes`` (1, 1917, 4) normalised
``(ymin, xmin, ymax, xmax)`` and ``scores`` (1, 1917, C + 1) after the sigmoid — the same
interface as the reference model in ``reference/detector``. The export uses torch's
TorchScript-based exporter (``dynamo=False``), which needs no extra package; opset 13.

TF ``SAME`` padding of the stride-2 convolutions is asymmetric (0 before, 1 after), which torch
expresses as an explicit ``F.pad`` before the convolution; exported, that is a ``Pad`` node whose
amounts come from a chain of constant shape ops. :func:`fold_pads` evaluates those amounts (they
are constants: the input is fixed at 300x300) and moves them into the following ``Conv``'s own
``pads`` attribute, which ONNX allows to be asymmetric; the graph computes the same numbers
without the five ``Pad`` nodes and their copies (about 2 ms of the 11 ms forward pass in
onnxruntime, with its layout reorders around them).
"""

from __future__ import annotations

import hashlib
import io
import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ecgrasp.errors import DetectorError

OPSET = 13
#: The class list and provenance written beside every exported model (``<model>.onnx.json``).
META_FORMAT = "ecgrasp.ssdlite_mobilenet_v2.onnx/1"
#: The shipped COCO model: ``ecgrasp detector export`` of the shipped weights (a test exports
#: it again and compares the bytes), and its class list.
DEFAULT_ONNX = Path(__file__).parent / "weights" / "ssdlite_mobilenet_v2_coco.onnx"
DEFAULT_ONNX_SHA256 = "86770d065168a5e9dc192b90ff9efd7ecae6b1f78975380f69ec55ffc2e636db"


def meta_path(onnx_path: str | os.PathLike) -> Path:
    """Where the class list of an ONNX model lives: ``<model>.onnx.json``."""
    return Path(str(onnx_path) + ".json")


@dataclass(frozen=True)
class OnnxModel:
    """An ONNX detector model read from disk: its bytes, class list and provenance."""

    data: bytes
    class_names: list[str]
    coco_ids: list[int]
    path: Path
    sha256: str
    meta: dict[str, Any]


def onnx_bytes(model: Any, *, fold: bool = True) -> bytes:
    """The ONNX serialisation of a :class:`DecodedSSD` (fixed batch 1, 300x300 input); with
    ``fold``, its padding folded into the convolutions (:func:`fold_pads`)."""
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
    return fold_pads(buf.getvalue()) if fold else buf.getvalue()


def fold_pads(data: bytes) -> bytes:
    """The ONNX model ``data`` with every zero-valued constant ``Pad`` that feeds only ``Conv``
    nodes moved into those convolutions' ``pads``, and the nodes left unused removed."""
    import numpy as np
    import onnx
    from onnx import helper
    from onnx.reference import ReferenceEvaluator

    model = onnx.load_from_string(data)
    g = model.graph
    producer = {o: n for n in g.node for o in n.output}
    consumers: dict[str, list[Any]] = {}
    for n in g.node:
        for i in n.input:
            consumers.setdefault(i, []).append(n)
    graph_inputs = {i.name for i in g.input}

    def ancestors(name: str, out: list[Any], seen: set[str]) -> bool:
        """Collect the nodes computing ``name``; False when it depends on a graph input."""
        if name in seen or name == "":
            return True
        seen.add(name)
        if name in graph_inputs:
            return False
        n = producer.get(name)
        if n is None:  # an initializer
            return True
        ok = all(ancestors(i, out, seen) for i in n.input)
        out.append(n)
        return ok

    pads = [n for n in g.node if n.op_type == "Pad"]
    folded = 0
    for pad in pads:
        mode = next((a.s for a in pad.attribute if a.name == "mode"), b"constant")
        users = consumers.get(pad.output[0], [])
        if mode != b"constant" or not users or any(u.op_type != "Conv" for u in users):
            continue
        if len(pad.input) > 2 and pad.input[2]:
            continue  # a padding value other than the default 0
        nodes: list[Any] = []
        if not ancestors(pad.input[1], nodes, set()):
            continue
        sub = helper.make_model(
            helper.make_graph(
                nodes, "pads", [], [helper.make_tensor_value_info(pad.input[1], 7, None)],
                list(g.initializer),
            ),
            opset_imports=model.opset_import,
        )  # fmt: skip
        amounts = np.asarray(ReferenceEvaluator(sub).run(None, {})[0]).reshape(-1)
        if len(amounts) != 8 or np.any(amounts[:2] != 0) or np.any(amounts[4:6] != 0):
            continue  # only spatial padding of an NCHW tensor folds into a Conv
        top, left, bottom, right = (int(v) for v in amounts[[2, 3, 6, 7]])
        for conv in users:
            old = next((list(a.ints) for a in conv.attribute if a.name == "pads"), [0, 0, 0, 0])
            new = [old[0] + top, old[1] + left, old[2] + bottom, old[3] + right]
            keep = [a for a in conv.attribute if a.name not in ("pads", "auto_pad")]
            del conv.attribute[:]
            conv.attribute.extend([*keep, helper.make_attribute("pads", new)])
            conv.input[0] = pad.input[0]
        folded += 1
    if folded:
        # drop what no longer feeds an output (the Pad nodes and their constant chains)
        needed = {o.name for o in g.output}
        alive = []
        for n in reversed(list(g.node)):
            if any(o in needed for o in n.output):
                alive.append(n)
                needed.update(i for i in n.input if i)
        del g.node[:]
        g.node.extend(reversed(alive))
    onnx.checker.check_model(model)
    return model.SerializeToString()


def export_onnx(
    model: Any,
    path: str | os.PathLike,
    *,
    class_names: list[str],
    coco_ids: list[int],
    weights_sha256: str,
    overwrite: bool = False,
) -> Path:
    """Write :func:`onnx_bytes` of ``model`` atomically to ``path``, and beside it
    (:func:`meta_path`) its class list and provenance, which the ONNX backends read."""
    import onnx
    import torch

    from ecgrasp.errors import ArtifactError
    from ecgrasp.io.atomic import atomic_output

    data = onnx_bytes(model)
    meta = {
        "format": META_FORMAT,
        "class_names": list(class_names),
        "coco_ids": [int(i) for i in coco_ids],
        "onnx_sha256": hashlib.sha256(data).hexdigest(),
        "weights_sha256": weights_sha256,
        "exported_with": {"torch": torch.__version__, "onnx": onnx.__version__, "opset": OPSET},
        "input": {"name": "image", "shape": [1, 3, 300, 300], "range": [-1.0, 1.0]},
        "outputs": ["boxes", "scores"],
    }
    try:
        with atomic_output(meta_path(path), overwrite=overwrite) as tmp:
            tmp.write_text(json.dumps(meta, indent=1) + "\n")
        with atomic_output(path, overwrite=overwrite) as tmp:
            tmp.write_bytes(data)
    except ArtifactError as err:
        raise DetectorError(str(err)) from err
    return Path(path)


def load_onnx_model(path: str | os.PathLike | None = None) -> OnnxModel:
    """Read an ONNX detector model and its class list (default: the shipped COCO model,
    sha256-checked). No torch.

    Raises :class:`DetectorError` for a missing or corrupt file, or a missing or malformed
    class list (``<model>.onnx.json``, written by ``ecgrasp detector export``).
    """
    default = path is None
    p = DEFAULT_ONNX if default else Path(path)
    fix = "reinstall ecgrasp" if default else "export it again with `ecgrasp detector export`"
    if not p.is_file():
        raise DetectorError(f"ONNX model {p} not found; {fix}")
    data = p.read_bytes()
    sha = hashlib.sha256(data).hexdigest()
    if default and sha != DEFAULT_ONNX_SHA256:
        raise DetectorError(
            f"ONNX model {p} is corrupt: sha256 {sha}, expected {DEFAULT_ONNX_SHA256}; {fix}"
        )
    mp = meta_path(p)
    try:
        meta = json.loads(mp.read_text())
    except FileNotFoundError:
        raise DetectorError(
            f"ONNX model {p} has no class list {mp.name} beside it; {fix}"
        ) from None
    except (OSError, ValueError) as err:
        raise DetectorError(f"cannot read the class list {mp}: {err}; {fix}") from err
    try:
        names = [str(n) for n in meta["class_names"]]
        ids = [int(i) for i in meta["coco_ids"]]
        ok = meta.get("format") == META_FORMAT and len(names) == len(ids) > 1
    except (KeyError, TypeError, ValueError):
        ok = False
    if not ok:
        raise DetectorError(f"{mp} is not an ecgrasp ONNX class list ({META_FORMAT}); {fix}")
    if meta.get("onnx_sha256") not in (None, sha):
        raise DetectorError(f"{mp} describes another model (its onnx_sha256 differs); {fix}")
    return OnnxModel(data, names, ids, p, sha, meta)


def load_onnxruntime_session(data: bytes, *, num_threads: int | None = None) -> Any:
    """An onnxruntime inference session of ONNX bytes on the CPU (``num_threads`` intra-op
    threads, default onnxruntime's; idle threads do not spin, so they leave the cores to the
    geometry between forward passes)."""
    import onnxruntime as ort

    so = ort.SessionOptions()
    if num_threads is not None:
        so.intra_op_num_threads = int(num_threads)
    so.inter_op_num_threads = 1
    so.add_session_config_entry("session.intra_op.allow_spinning", "0")
    so.log_severity_level = 3  # errors only: its warnings are not the user's business
    try:
        return ort.InferenceSession(data, so, providers=["CPUExecutionProvider"])
    except Exception as err:  # onnxruntime raises its own Fail/InvalidGraph/... kinds
        msg = str(err).strip().splitlines()[0][:200] if str(err).strip() else type(err).__name__
        raise DetectorError(f"onnxruntime cannot load the ONNX model: {msg}") from err


def load_opencv_net(data: bytes) -> Any:
    """A ``cv2.dnn`` network from ONNX bytes, on the CPU."""
    import cv2
    import numpy as np

    try:
        net = cv2.dnn.readNetFromONNX(np.frombuffer(data, dtype=np.uint8))
    except cv2.error as err:
        raise DetectorError(f"OpenCV cannot load the ONNX model: {str(err).strip()[:200]}") from err
    return net
