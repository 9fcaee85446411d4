"""Shared fixtures of the detector tests: the real reference images and one loaded detector."""

from __future__ import annotations

import json

import numpy as np
import pytest
import shared_data
from detect_logs import REFERENCE_DIR, load_reference_image


@pytest.fixture(scope="session")
def reference_detections() -> dict:
    """The reference detector's detections (a test using it is marked
    ``realdata("reference/detector")``; the skip here only backs the marker up)."""
    shared_data.require("reference/detector")
    return json.loads((REFERENCE_DIR / "reference_detections.json").read_text())


@pytest.fixture(scope="session")
def reference_images(reference_detections) -> dict[str, np.ndarray]:
    """coffee.png and the nine uois frames (marked ``realdata("realdata", "reference/
    detector")``)."""
    shared_data.require("realdata", "reference/detector")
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

    return load_detector(backend="torch")
