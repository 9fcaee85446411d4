"""Random streams seeded by a frame's content, so that one frame gives one result.

RANSAC (the table plane of ``segment`` and of ``detect``'s table ROI) draws from a generator
seeded by ``--seed`` (``pipeline.seed``) *and* a 64-bit hash of the frame's depth image, mixed by
:class:`numpy.random.SeedSequence`: the same frame gives the same result wherever it sits in a
log (first or fourth, alone with ``--frames 3`` or among others), and two frames that differ by
one reading get independent streams.
"""

from __future__ import annotations

import hashlib

import numpy as np


def content_hash(depth_m: np.ndarray) -> int:
    """64-bit hash (BLAKE2b) of a depth image's readings.

    Parameters
    ----------
    depth_m : ndarray, (H, W) float
        Depth in metres; NaN, 0 and negative values (no reading) all hash alike.

    Returns
    -------
    int
        In [0, 2**64). The shape is part of the hash.
    """
    d = np.asarray(depth_m, dtype=np.float32)
    d = np.ascontiguousarray(np.where(np.isfinite(d) & (d > 0), d, np.float32(0.0)))
    h = hashlib.blake2b(digest_size=8)
    h.update(np.asarray(d.shape, dtype=np.int64).tobytes())
    h.update(d.tobytes())
    return int.from_bytes(h.digest(), "little")


def frame_rng(seed: int, depth_m: np.ndarray) -> np.random.Generator:
    """The generator for one frame: ``SeedSequence([seed, content_hash(depth_m)])``.

    ``seed`` may be any integer (taken modulo 2**64).
    """
    entropy = [int(seed) % 2**64, content_hash(depth_m)]
    return np.random.default_rng(np.random.SeedSequence(entropy))
