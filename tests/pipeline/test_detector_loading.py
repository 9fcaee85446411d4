"""The detector loaded on a second thread (stages/detector_loading.py): the same detector as a
direct load, its errors raised where the loading used to raise them, one line from the CLI."""

from __future__ import annotations

import subprocess
import sys
import threading
from pathlib import Path

import pytest

from ecgrasp.detect.detector import load_detector
from ecgrasp.errors import DetectorError
from ecgrasp.stages.detector_loading import DetectorLoading

ECGRASP = str(Path(sys.executable).parent / "ecgrasp")
SAMPLE = Path(__file__).resolve().parents[2] / "sample_data" / "experiment3.mcap"


def test_the_loaded_detector_is_the_direct_load():
    direct = load_detector(None, backend="onnxruntime")
    loading = DetectorLoading(None, backend="onnxruntime")
    loaded = loading.result()
    assert loaded.weights_sha256 == direct.weights_sha256
    assert loaded.class_names == direct.class_names
    assert loaded.backend == "onnxruntime"
    assert loading.result() is loaded  # asked twice, loaded once


def test_a_loading_error_is_raised_by_result_not_before(tmp_path):
    bad = tmp_path / "bad.onnx"
    bad.write_bytes(b"not a model")
    loading = DetectorLoading(bad, backend="onnxruntime")  # no error yet
    with pytest.raises(DetectorError, match=r"has no class list bad\.onnx\.json"):
        loading.result()


def _loading_threads() -> list[threading.Thread]:
    return [t for t in threading.enumerate() if t.name.startswith("ecgrasp-detector")]


@pytest.mark.parametrize("how", ["result", "then"])
def test_the_loading_thread_ends_with_what_it_was_given(how):
    loading = DetectorLoading(None, backend="onnxruntime")
    if how == "result":
        loading.result()
    else:
        assert loading.then(lambda det, k: (det.backend, k), 7).result() == ("onnxruntime", 7)
    for t in _loading_threads():
        t.join(timeout=10)
    assert _loading_threads() == []


def test_then_raises_the_loading_error(tmp_path):
    bad = tmp_path / "bad.onnx"
    bad.write_bytes(b"not a model")
    future = DetectorLoading(bad, backend="onnxruntime").then(lambda det: det)
    with pytest.raises(DetectorError, match=r"has no class list bad\.onnx\.json"):
        future.result()


def test_place_with_a_corrupt_model_says_so_in_one_line(tmp_path):
    bad = tmp_path / "bad.onnx"
    bad.write_bytes(b"not a model")
    cfg = tmp_path / "c.toml"
    cfg.write_text(f'[detect]\nweights = "{bad}"\n')
    out = tmp_path / "plan.json"
    r = _place(SAMPLE, cfg, out)
    assert r.returncode == 1 and r.stdout == ""
    lines = r.stderr.splitlines()
    assert len(lines) == 1 and "has no class list bad.onnx.json" in lines[0], r.stderr
    assert not out.exists()


def test_an_unreadable_log_is_reported_before_a_corrupt_model(tmp_path):
    bad = tmp_path / "bad.onnx"
    bad.write_bytes(b"not a model")
    cfg = tmp_path / "c.toml"
    cfg.write_text(f'[detect]\nweights = "{bad}"\n')
    log = tmp_path / "broken.mcap"
    log.write_bytes(b"\x89MCAP0\r\n" + b"\0" * 64)
    r = _place(log, cfg, tmp_path / "p.json")
    assert r.returncode == 1 and len(r.stderr.splitlines()) == 1
    assert "class list" not in r.stderr and "broken.mcap is truncated" in r.stderr, r.stderr


def _place(log: Path, cfg: Path, out: Path) -> subprocess.CompletedProcess:
    cmd = [ECGRASP, "place", str(log), "--config", str(cfg), "-o", str(out)]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize(
    "weights, backend", [(None, "torch"), ("w.pt", "onnxruntime"), ("w.pt", "opencv")]
)
def test_a_detector_that_needs_torch_is_loaded_in_the_callers_thread(tmp_path, weights, backend):
    """torch's import would hold the GIL for seconds on the second thread: no thread starts,
    and the loading (here failing: no such file) happens when the detector is asked for."""
    path = None if weights is None else tmp_path / weights
    before = set(_loading_threads())
    loading = DetectorLoading(path, backend=backend)
    assert set(_loading_threads()) == before and loading.load_ms is None
    if path is not None:
        future = loading.then(lambda det: det)
        assert future.done()
        with pytest.raises(DetectorError):
            future.result()
        assert loading.load_ms is not None
