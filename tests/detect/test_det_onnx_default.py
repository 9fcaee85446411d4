"""The shipped ONNX model, the default onnxruntime backend, and no torch at run time."""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys

import numpy as np
import pytest
from detect_logs import load_reference_image


def test_the_shipped_model_is_pinned_and_names_the_weights_classes():
    from ecgrasp.detect.checkpoint import DEFAULT_WEIGHTS_SHA256
    from ecgrasp.detect.onnx_export import (
        DEFAULT_ONNX,
        DEFAULT_ONNX_SHA256,
        load_onnx_model,
        meta_path,
    )

    assert hashlib.sha256(DEFAULT_ONNX.read_bytes()).hexdigest() == DEFAULT_ONNX_SHA256
    m = load_onnx_model()
    assert m.sha256 == DEFAULT_ONNX_SHA256 and len(m.class_names) == 91
    assert m.class_names[47] == "cup" and m.coco_ids[47] == 47
    meta = json.loads(meta_path(DEFAULT_ONNX).read_text())
    assert meta["weights_sha256"] == DEFAULT_WEIGHTS_SHA256


def test_exporting_the_shipped_weights_again_gives_the_shipped_bytes(torch_detector):
    import onnx

    from ecgrasp.detect.onnx_export import DEFAULT_ONNX_SHA256, onnx_bytes

    data = onnx_bytes(torch_detector.model)
    assert hashlib.sha256(data).hexdigest() == DEFAULT_ONNX_SHA256
    ops = [n.op_type for n in onnx.load_from_string(data).graph.node]
    assert "Pad" not in ops and ops.count("Conv") == 88  # the padding lives in the convs


def test_folding_the_padding_changes_no_number(torch_detector):
    from ecgrasp.detect.onnx_export import load_onnxruntime_session, onnx_bytes

    x = np.random.default_rng(0).uniform(-1, 1, (1, 3, 300, 300)).astype(np.float32)
    plain = load_onnxruntime_session(onnx_bytes(torch_detector.model, fold=False))
    folded = load_onnxruntime_session(onnx_bytes(torch_detector.model))
    for a, b in zip(plain.run(None, {"image": x}), folded.run(None, {"image": x}), strict=True):
        assert np.abs(a - b).max() < 1e-5


def _iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    lt = np.maximum(a[:, :2], b[:, :2])
    rb = np.minimum(a[:, 2:], b[:, 2:])
    inter = np.prod(np.clip(rb - lt, 0, None), axis=1)
    area = lambda r: np.prod(r[:, 2:] - r[:, :2], axis=1)  # noqa: E731
    return inter / (area(a) + area(b) - inter)


@pytest.mark.realdata("realdata", "reference/detector")
@pytest.mark.parametrize("backend", ["onnxruntime", "opencv"])
def test_the_onnx_backends_detect_what_torch_detects(backend, torch_detector):
    from ecgrasp.detect.detector import load_detector

    det = load_detector(backend=backend)  # the shipped ONNX model
    assert det.backend == backend and det.model is None
    n = 0
    for key in ("coffee.png", *(f"uois/image_{i:04d}.npy" for i in range(9))):
        img = load_reference_image(key)
        a = torch_detector.detect(img, score_threshold=0.3)
        b = det.detect(img, score_threshold=0.3)
        assert list(a.labels) == list(b.labels), key
        np.testing.assert_allclose(a.scores, b.scores, atol=1e-3)
        if len(a):
            assert _iou(a.boxes_xyxy_px, b.boxes_xyxy_px).min() >= 0.99, key
        n += len(a)
    assert n >= 10  # the comparison saw detections


@pytest.mark.parametrize("command", ["place", "detect"])
def test_the_default_backend_never_imports_torch(command, tmp_path):
    # (nor scipy, open3d or numpy.ma: each costs a cold start tens to hundreds of ms; numpy.ma
    # comes with numpy's plain np.unique, np.median(axis=...) and np.percentile of a list)
    out = tmp_path / ("plan.json" if command == "place" else "det.npz")
    code = (
        "import sys\n"
        "from typer.testing import CliRunner\n"
        "from ecgrasp_cli.app import app\n"
        f"r = CliRunner().invoke(app, [{command!r}, 'sample_data/experiment3.mcap', '-o', "
        f"{str(out)!r}])\n"
        "assert r.exit_code == 0, r.output\n"
        "print(','.join(m for m in ('torch', 'scipy', 'open3d', 'numpy.ma') if m in sys.modules))\n"
    )
    r = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT
    )
    lines = r.stdout.strip().splitlines()
    assert (lines[-1] if lines else "") == ""
    assert out.exists()


def test_a_model_without_its_class_list_is_one_clear_error(tmp_path):
    from ecgrasp.detect.detector import load_detector
    from ecgrasp.detect.onnx_export import DEFAULT_ONNX
    from ecgrasp.errors import DetectorError

    p = tmp_path / "m.onnx"
    p.write_bytes(DEFAULT_ONNX.read_bytes())
    with pytest.raises(DetectorError, match=r"has no class list m\.onnx\.json beside it"):
        load_detector(p)
    (tmp_path / "m.onnx.json").write_text('{"format": "other"}')
    with pytest.raises(DetectorError, match="is not an ecgrasp ONNX class list"):
        load_detector(p)


ROOT = __import__("pathlib").Path(__file__).resolve().parents[2]
