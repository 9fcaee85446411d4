"""Temporal fusion of depth frames of a static scene (``ecgrasp place --fuse K``).

A time-of-flight camera's depth noise is independent from frame to frame, while the scene of a
tabletop log is static: the per-pixel median of K frames cuts the noise (σ/√K·√(π/2) for the
median of Gaussian noise) and removes flying pixels and dropouts that appear in a minority of
the frames.

Fusion assumes one scene: :func:`scene_change_share` measures how far two frames disagree (the
share of pixels read in both whose depths differ by more than a few centimetres, a pixel's
3x3 neighbourhood allowed for) and :func:`same_scene` / :func:`scene_ranges` split a log into
runs of frames of one scene. The thresholds, and the data that chose them, are in
``docs/logs.md`` ("Scenes").
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np

#: Two readings of one pixel "disagree" when they differ by more than this (metres) ...
SCENE_TOLERANCE_M = 0.03
#: ... or this share of the depth, if larger (time-of-flight noise grows with the distance).
SCENE_RELATIVE_TOLERANCE = 0.02
#: Two frames show one scene while at most this share of their common pixels disagree.
#: Simulated static logs (Kinect v2 noise, flying pixels): 0.01-0.3 % at 3 cm; the 9 real
#: ``uois`` scenes, consecutive pairs: 7.5-97 %; the 10 ``6dof-graspnet`` scenes: >= 4.5 %.
SCENE_CHANGE_SHARE = 0.01
#: Every ``SCENE_SAMPLE_STEP``-th pixel of every such row is compared (1/16 of the pixels).
SCENE_SAMPLE_STEP = 4
#: A frame with readings on less than this share of its pixels does not start or end a scene.
MIN_VALID_DEPTH_SHARE = 0.2


def valid_fraction(depth_m: np.ndarray) -> float:
    """Share of pixels with a reading (finite and > 0) in a (H, W) depth image."""
    d = np.asarray(depth_m)
    return float(np.count_nonzero(np.isfinite(d) & (d > 0)) / max(d.size, 1))


def fuse_depth(depths_m: Sequence[np.ndarray], *, min_valid_share: float = 0.5) -> np.ndarray:
    """Per-pixel median of several depth images of one static scene.

    Parameters
    ----------
    depths_m : sequence of ndarray, each (H, W) float
        Depth in metres, NaN or 0 = no reading, all of one shape.
    min_valid_share : float
        A pixel gets a fused value only if at least this share of the frames read it; a reading
        seen in fewer frames (a flying pixel, a dropout's neighbour) is dropped.

    Returns
    -------
    ndarray, (H, W) float32
        The fused depth, NaN where too few frames had a reading.
    """
    if len(depths_m) == 0:
        raise ValueError("fuse_depth needs at least one depth image")
    shapes = {np.shape(d) for d in depths_m}
    if len(shapes) != 1:
        raise ValueError(f"depth images to fuse differ in shape: {sorted(shapes)}")
    if len(depths_m) == 1:
        d = np.asarray(depths_m[0], dtype=np.float32)
        return np.where(d > 0, d, np.nan).astype(np.float32)
    stack = np.stack([np.asarray(d, dtype=np.float32) for d in depths_m])
    stack[~(stack > 0)] = np.nan  # 0, negative and NaN are "no reading"
    n_valid = np.count_nonzero(np.isfinite(stack), axis=0)
    # sort along time (NaN last), then take the median of the first n_valid entries per pixel
    stack.sort(axis=0)
    k = len(depths_m)
    lo = np.clip((n_valid - 1) // 2, 0, k - 1)
    hi = np.clip(n_valid // 2, 0, k - 1)
    rows = np.arange(stack.shape[1])[:, None]
    cols = np.arange(stack.shape[2])[None, :]
    fused = 0.5 * (stack[lo, rows, cols] + stack[hi, rows, cols])
    fused[n_valid < max(1, int(np.ceil(min_valid_share * k)))] = np.nan
    return fused.astype(np.float32)


def _readings(depth_m: np.ndarray) -> np.ndarray:
    d = np.asarray(depth_m, dtype=np.float32)
    return np.where(np.isfinite(d) & (d > 0), d, np.nan).astype(np.float32)


def _disagreeing(a: np.ndarray, b: np.ndarray, *, step: int) -> tuple[int, int]:
    """(pixels of ``a``'s sample read in both, those outside ``b``'s 3x3 range + tolerance)."""
    import cv2  # here: planning from an artifact (no frames to compare) stays free of OpenCV

    kernel = np.ones((3, 3), np.uint8)
    # the 3x3 range of b: a pixel on a depth edge that reads the other side in one frame
    # (sub-pixel jitter, a mixed "flying" pixel) still agrees with one of its neighbours
    hi = cv2.dilate(np.nan_to_num(b, nan=-np.inf), kernel)[::step, ::step]
    lo = cv2.erode(np.nan_to_num(b, nan=np.inf), kernel)[::step, ::step]
    x = a[::step, ::step]
    both = np.isfinite(x) & np.isfinite(b[::step, ::step])
    x, lo, hi = x[both], lo[both], hi[both]
    tol = np.maximum(SCENE_TOLERANCE_M, SCENE_RELATIVE_TOLERANCE * x)
    return int(x.size), int(np.count_nonzero((x < lo - tol) | (x > hi + tol)))


def scene_change_share(
    ref_depth_m: np.ndarray, depth_m: np.ndarray, *, step: int = SCENE_SAMPLE_STEP
) -> float:
    """Share of the pixels read in both frames whose depths disagree (0 = same scene).

    A pixel of one frame disagrees when its depth lies more than ``max(SCENE_TOLERANCE_M,
    SCENE_RELATIVE_TOLERANCE * z)`` outside the range of the other frame's 3x3 neighbourhood
    around it; both directions are counted and the larger share is returned. Only every
    ``step``-th pixel of every ``step``-th row is tested.

    Parameters
    ----------
    ref_depth_m, depth_m : ndarray, (H, W) float
        Depth in metres of two frames of one camera, NaN or <= 0 = no reading.
    step : int
        Pixel subsampling of the test.

    Returns
    -------
    float
        In [0, 1]; 1.0 when the frames share less than 1 % of the tested pixels.
    """
    a, b = _readings(ref_depth_m), _readings(depth_m)
    if a.shape != b.shape:
        raise ValueError(f"depth images to compare differ in shape: {a.shape} and {b.shape}")
    n_ab, out_ab = _disagreeing(a, b, step=step)
    n_ba, out_ba = _disagreeing(b, a, step=step)
    n_tested = a[::step, ::step].size
    if min(n_ab, n_ba) < 0.01 * n_tested:
        return 1.0
    return max(out_ab / n_ab, out_ba / n_ba)


def same_scene(
    ref_depth_m: np.ndarray, depth_m: np.ndarray, *, max_share: float = SCENE_CHANGE_SHARE
) -> bool:
    """Whether two depth frames show one static scene (:func:`scene_change_share` <= max)."""
    return scene_change_share(ref_depth_m, depth_m) <= max_share


def scene_ranges(
    depths_m: Iterable[np.ndarray], *, max_share: float = SCENE_CHANGE_SHARE
) -> list[tuple[int, int]]:
    """Split a sequence of depth frames into scenes: runs of frames like the run's first.

    Each frame is compared with the first valid frame of the current scene (its reference);
    a frame that differs (:func:`same_scene`) starts a new one. A frame with readings on less
    than :data:`MIN_VALID_DEPTH_SHARE` of its pixels joins the current scene.

    Parameters
    ----------
    depths_m : iterable of ndarray, each (H, W) float
        Depth in metres in log order (consumed once; a generator is fine).

    Returns
    -------
    list of (first, last)
        0-based inclusive frame ranges, in order, covering every frame; [] for no frames.
    """
    ranges: list[list[int]] = []
    ref = None
    for k, d in enumerate(depths_m):
        valid = valid_fraction(d) >= MIN_VALID_DEPTH_SHARE
        if not ranges or (
            valid and ref is not None and not same_scene(ref, d, max_share=max_share)
        ):
            ranges.append([k, k])
            ref = d if valid else None
            continue
        ranges[-1][1] = k
        if ref is None and valid:
            ref = d
    return [(a, b) for a, b in ranges]
