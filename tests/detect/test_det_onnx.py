"""ONNX export and the cv2.dnn backend: same detections as torch within tolerance."""

from __future__ import annotations

import numpy as np
import pytest
from detect_logs import load_reference_image
from typer.testing import CliRunner

from ecgrasp_cli.app import app

runner = CliRunner()


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    out = tmp_path_factory.mktemp("onnx") / "ssd.onnx"
    r = runner.invoke(app, ["detector", "export", "-o", str(out), "--json"])
    assert r.exit_code == 0, r.output
    return out


def test_export_refuses_to_overwrite(exported):
    r = runner.invoke(app, ["detector", "export", "-o", str(exported)])
    assert r.exit_code == 1 and "already exists; pass --overwrite" in str(r.exception)


@pytest.mark.realdata("realdata", "reference/detector")
def test_opencv_backend_matches_torch(exported, torch_detector):
    from ecgrasp.detect.detector import load_detector

    cv = load_detector(exported, backend="opencv")
    assert cv.backend == "opencv"
    for key in ("coffee.png", "uois/image_0003.npy", "uois/image_0008.npy"):
        img = load_reference_image(key)
        a = torch_detector.detect(img, score_threshold=0.3)
        b = cv.detect(img, score_threshold=0.3)
        assert list(a.labels) == list(b.labels), key
        np.testing.assert_allclose(a.scores, b.scores, atol=1e-3)
        np.testing.assert_allclose(a.boxes_xyxy_px, b.boxes_xyxy_px, atol=0.5)


@pytest.mark.realdata
def test_raw_outputs_of_both_backends_agree(exported, torch_detector):
    from ecgrasp.detect.detector import load_detector, preprocess

    cv = load_detector(exported, backend="opencv")
    x = preprocess([load_reference_image("uois/image_0001.npy")])
    bt, st = torch_detector.raw(x)
    bc, sc = cv.raw(x)
    assert bc.shape == (1, 1917, 4) and sc.shape == (1, 1917, 91)
    assert np.abs(bt - bc).max() < 1e-4 and np.abs(st - sc).max() < 1e-4


def test_onnx_file_needs_the_opencv_backend(exported):
    from ecgrasp.detect.detector import load_detector
    from ecgrasp.errors import DetectorError

    with pytest.raises(DetectorError, match="is an ONNX file; use it with --backend onnxruntime"):
        load_detector(exported, backend="torch")


def test_broken_onnx_is_reported(exported, tmp_path):
    from ecgrasp.detect.detector import load_detector
    from ecgrasp.errors import DetectorError

    p = tmp_path / "broken.onnx"
    p.write_bytes(b"\x08\x07garbage")
    (tmp_path / "broken.onnx.json").write_text(
        (exported.parent / "ssd.onnx.json").read_text().replace('"onnx_sha256"', '"_sha"')
    )
    with pytest.raises(DetectorError, match="OpenCV cannot load the ONNX model"):
        load_detector(p, backend="opencv")
    with pytest.raises(DetectorError, match="onnxruntime cannot load the ONNX model"):
        load_detector(p, backend="onnxruntime")


@pytest.mark.realdata("reference/detector")
def test_detect_command_with_the_opencv_backend(exported, tmp_path):
    from detect_logs import write_log

    from ecgrasp.io.artifact import read_artifact

    log = write_log(tmp_path / "coffee.mcap", [load_reference_image("coffee.png")])
    out = tmp_path / "det.npz"
    args = ["detect", str(log), "-o", str(out), "--roi", "full", "--backend", "opencv"]
    r = runner.invoke(app, [*args, "--weights", str(exported)])
    assert r.exit_code == 0, r.output
    art = read_artifact(out)
    assert art.provenance["parameters"]["backend"] == "opencv"
    t = art.frames[0].tables["detections"]
    i = list(t["label"]).index("cup")
    assert abs(float(t["score"][i]) - 0.9623) < 0.01
