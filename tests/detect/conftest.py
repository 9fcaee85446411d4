"""Shared fixtures of the detector tests: the real reference images and one loaded detector."""

from __future__ import annotations

import json

import numpy as np
import pytest
from detect_logs import REFERENCE_DIR, load_reference_image


@pytest.fixture(scope="session")
def reference_detections() -> dict:
    p = REFERENCE_DIR / "reference_detections.json"
    if not p.is_file():
        pytest.skip(f"{p} not available")
    return json.loads(p.read_text())


@pytest.fixture(scope="session")
def reference_images(reference_detections) -> dict[str, np.ndarray]:
    return {k: load_reference_image(k) for k in reference_detections}


@pytest.fixture(scope="module", autouse=True)
def _one_torch_thread():
    """One torch thread in these tests: with 2 threads on the 2 shared, busy cores torch's
    OpenMP workers thrash (a forward pass went from 45 ms to > 1 s under load)."""
    import torch

    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


@pytest.fixture(scope="session")
def torch_detector():
    from ecgrasp.detect.detector import load_detector

    return load_detector()
