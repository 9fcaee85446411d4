"""The table plane of one RGB-D frame as the segment stage fits it: fitted once per scene, it is
handed to the detector's table crop and to the segmentation (``ecgrasp place``), and the detect
stage fits it the same way on its own."""

from __future__ import annotations

from typing import Any

from ecgrasp.content_seed import frame_rng


def frame_plane(fr: Any, *, params: Any = None, seed: int = 0) -> Any:
    """The table plane (``ecgrasp.segment.plane.PlaneFit``) of one
    :class:`~ecgrasp.camera.RGBDFrame` as :func:`ecgrasp.stages.segment.segment_log_frame`
    fits it with ``params`` (``SegmentParams``, default: the defaults) and ``seed`` (mixed with
    the frame's depth, :func:`ecgrasp.content_seed.frame_rng`)."""
    from ecgrasp.segment.table_stage import fit_frame_plane

    return fit_frame_plane(
        fr.depth_m,
        fr.intrinsics,
        params=params,
        T_base_from_camera=fr.T_base_from_camera,
        rng=frame_rng(seed, fr.depth_m),
    )
