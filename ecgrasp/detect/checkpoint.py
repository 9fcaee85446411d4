"""Detector weight files: what they hold, how they are saved, checked and loaded.

A weights file is a ``torch.save`` of a plain dict (loaded with ``weights_only=True``, so no code
runs on load):

- ``format``: ``"ecgrasp.ssdlite_mobilenet_v2/1"``;
- ``class_names``: list of ``num_classes + 1`` names, index 0 ``"background"``; for the COCO
  weights index k is COCO id k (``"???"`` for unused ids);
- ``coco_ids``: list, the COCO id of each class index (-1 for a class that is not in COCO);
- ``state_dict``: :class:`~ecgrasp.detect.mobilenet_ssdlite.SSDLiteMobileNetV2` weights (the
  large tensors stored as float16, see :func:`save_checkpoint`; all cast to float32 on load);
- ``source``: dict of provenance (package, integrity, conversion checks / training run).

The shipped COCO weights are pinned by :data:`DEFAULT_WEIGHTS_SHA256`.
"""

from __future__ import annotations

import hashlib
import io
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ecgrasp.errors import DetectorError

FORMAT = "ecgrasp.ssdlite_mobilenet_v2/1"
DEFAULT_WEIGHTS = Path(__file__).parent / "weights" / "ssdlite_mobilenet_v2_coco.pt"
DEFAULT_WEIGHTS_SHA256 = "c7070ccffb78a59489aa1921fdb193ff9b5f22846c83f01dcdc8cade1be1d2bd"


@dataclass
class Checkpoint:
    """The content of a weights file (see module docstring); ``state_dict`` is float32 torch."""

    class_names: list[str]
    coco_ids: list[int]
    state_dict: dict[str, Any]
    source: dict[str, Any] = field(default_factory=dict)
    path: Path | None = None
    sha256: str = ""

    @property
    def num_classes(self) -> int:
        """Classes without the background."""
        return len(self.class_names) - 1


def file_sha256(path: str | os.PathLike) -> str:
    """Hex SHA-256 of a file."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def save_checkpoint(
    path: str | os.PathLike,
    *,
    state_dict: dict[str, Any],
    class_names: list[str],
    coco_ids: list[int],
    source: dict[str, Any],
    half_min_numel: int | None = 200_000,
    overwrite: bool = False,
) -> str:
    """Write a weights file atomically; returns its sha256.

    Parameters
    ----------
    state_dict : dict of str to tensor or ndarray
        Module weights (float32).
    half_min_numel : int or None
        Store tensors of at least this many elements as float16, the others as float32
        (``None``: all float32). With the default the shipped file is 14 MB instead of 18 MB
        and the scores move by < 1e-3; all-float16 (9 MB) moves them by up to 9e-3 on the
        reference images, too close to the 0.01 tolerance.
    """
    import torch

    from ecgrasp.errors import ArtifactError
    from ecgrasp.io.atomic import atomic_output

    if len(class_names) != len(coco_ids):
        raise DetectorError("class_names and coco_ids differ in length")
    sd = {}
    for k, v in state_dict.items():
        t = torch.as_tensor(np.asarray(v) if not isinstance(v, torch.Tensor) else v).detach()
        small = half_min_numel is None or t.numel() < half_min_numel
        t = t.to(torch.float32 if small else torch.float16).contiguous().clone()
        sd[k] = t
    payload = {
        "format": FORMAT,
        "class_names": list(class_names),
        "coco_ids": [int(i) for i in coco_ids],
        "state_dict": sd,
        "source": source,
    }
    try:
        # Saved through a buffer: torch names the zip's root folder after the file, and the
        # temporary file's random name would make the bytes (and the sha256) differ per run.
        buf = io.BytesIO()
        torch.save(payload, buf)
        with atomic_output(path, overwrite=overwrite) as tmp:
            tmp.write_bytes(buf.getvalue())
    except ArtifactError as err:
        raise DetectorError(str(err)) from err
    return file_sha256(path)


def load_checkpoint(path: str | os.PathLike | None = None) -> Checkpoint:
    """Load a weights file (default: the shipped COCO weights, whose sha256 is verified).

    Raises :class:`DetectorError` naming the file (and, for the shipped weights, the expected
    sha256) when it is missing, corrupt or not an ecgrasp detector weights file.
    """
    import torch

    default = path is None
    p = DEFAULT_WEIGHTS if default else Path(path)
    if not p.is_file():
        if default:
            raise DetectorError(
                f"detector weights {p} are missing (expected sha256 {DEFAULT_WEIGHTS_SHA256}); "
                "reinstall ecgrasp or rebuild them with `ecgrasp detector convert`"
            )
        raise DetectorError(f"detector weights {p} not found; give an existing --weights file")
    sha = file_sha256(p)
    if default and sha != DEFAULT_WEIGHTS_SHA256:
        raise DetectorError(
            f"detector weights {p} are corrupt: sha256 {sha}, expected {DEFAULT_WEIGHTS_SHA256}; "
            "reinstall ecgrasp or rebuild them with `ecgrasp detector convert`"
        )
    try:
        d = torch.load(p, map_location="cpu", weights_only=True)
    except Exception as err:  # torch raises many kinds for a damaged file
        raise DetectorError(
            f"cannot read detector weights {p} (sha256 {sha}): {type(err).__name__}; "
            "is it a file written by `ecgrasp detector convert` or `train`?"
        ) from err
    if not isinstance(d, dict) or d.get("format") != FORMAT:
        raise DetectorError(f"{p} is not an ecgrasp detector weights file (format {FORMAT})")
    try:
        sd = {k: v.to(torch.float32) for k, v in d["state_dict"].items()}
        return Checkpoint(
            class_names=[str(n) for n in d["class_names"]],
            coco_ids=[int(i) for i in d["coco_ids"]],
            state_dict=sd,
            source=dict(d.get("source", {})),
            path=p,
            sha256=sha,
        )
    except (KeyError, AttributeError, TypeError) as err:
        raise DetectorError(f"detector weights {p} lack {err}; the file is damaged") from err
