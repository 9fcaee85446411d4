"""Shared fixtures of the detector tests: the real reference images and one loaded detector."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

REFERENCE_DIR = Path(__file__).resolve().parents[2] / ".." / "shared" / "reference" / "detector"
REALDATA_DIR = Path(__file__).resolve().parents[2] / ".." / "shared" / "realdata"


def load_reference_image(key: str) -> np.ndarray:
    """RGB uint8 image of a ``reference_detections.json`` key."""
    import cv2

    if key.endswith(".png"):
        return cv2.cvtColor(cv2.imread(str(REFERENCE_DIR / key)), cv2.COLOR_BGR2RGB)
    return np.load(REALDATA_DIR / key, allow_pickle=True).item()["rgb"]


@pytest.fixture(scope="session")
def reference_detections() -> dict:
    p = REFERENCE_DIR / "reference_detections.json"
    if not p.is_file():
        pytest.skip(f"{p} not available")
    return json.loads(p.read_text())


@pytest.fixture(scope="session")
def reference_images(reference_detections) -> dict[str, np.ndarray]:
    return {k: load_reference_image(k) for k in reference_detections}


@pytest.fixture(scope="session")
def torch_detector():
    import torch

    from ecgrasp.detect.detector import load_detector

    torch.set_num_threads(2)
    return load_detector()
