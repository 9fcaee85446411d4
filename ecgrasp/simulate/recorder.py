"""Record a simulated scene as an iai_kinect2 ROS 2 MCAP log, with the ground truth.

Layout of the file (all timestamps from the fixed epoch :data:`EPOCH_NS`, so the same
arguments give byte-identical files):

- metadata record ``ecgrasp.scene``: ``target`` (class label), ``layout``, ``seed``,
  ``resolution``, ``frames``, ``generator``;
- ``/tf_static`` (once, at the epoch): base_link → kinect2_link → kinect2_rgb_optical_frame →
  kinect2_ir_optical_frame;
- ``/ecgrasp/ground_truth`` (once, JSON, see :mod:`ecgrasp.simulate.truth`);
- per frame k at ``EPOCH_NS + k · FRAME_PERIOD_NS`` (30 Hz): ``/kinect2/<res>/image_color_rect``
  (bgr8), ``/kinect2/<res>/image_depth_rect`` (16UC1, millimetres, 0 = no reading),
  ``/kinect2/<res>/camera_info`` and ``/ecgrasp/ground_truth/instance_mask`` (mono16, object
  id, 0 = background).
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from ecgrasp.io.topics import SCENE_METADATA
from ecgrasp.simulate import kinect
from ecgrasp.simulate.scene import Scene
from ecgrasp.simulate.truth import MASK_TOPIC, TRUTH_TOPIC, scene_to_dict
from ecgrasp.transforms import invert_transform

#: 2024-01-01T00:00:00Z, the start of every simulated recording.
EPOCH_NS = 1_704_067_200_000_000_000
#: 30 Hz.
FRAME_PERIOD_NS = 33_333_333


def depth_to_16uc1(depth_m: np.ndarray) -> np.ndarray:
    """(H, W) float metres (NaN = none) → uint16 millimetres (0 = none), rounded."""
    mm = np.rint(np.nan_to_num(np.asarray(depth_m, dtype=np.float64), nan=0.0) * 1000.0)
    return np.clip(mm, 0, 65535).astype(np.uint16)


def tf_chain(scene: Scene) -> list[tuple[str, str, np.ndarray]]:
    """The static transforms a Kinect on a robot publishes: (parent, child, T_parent_from_child)."""
    T_base_from_rgb = scene.T_base_from_camera @ invert_transform(kinect.T_RGB_FROM_IR)
    T_base_from_link = T_base_from_rgb @ invert_transform(kinect.T_LINK_FROM_RGB)
    return [
        (kinect.BASE_FRAME, kinect.LINK_FRAME, T_base_from_link),
        (kinect.LINK_FRAME, kinect.RGB_OPTICAL_FRAME, kinect.T_LINK_FROM_RGB),
        (kinect.RGB_OPTICAL_FRAME, kinect.IR_OPTICAL_FRAME, kinect.T_RGB_FROM_IR),
    ]


def record_scene(
    scene: Scene,
    path: str | os.PathLike,
    *,
    frames: int = 1,
    resolution: str = "sd",
    seed: int = 0,
    overwrite: bool = False,
    on_frame: Callable[[int], None] | None = None,
) -> dict[str, Any]:
    """Render ``frames`` noisy frames of ``scene`` and write them as a ROS 2 MCAP log.

    Parameters
    ----------
    scene : Scene
    path : path
        Output ``.mcap``; written atomically (nothing is left behind on failure).
    frames : int
        Number of frames (same scene, fresh noise each), ≥ 1.
    resolution : {"sd", "qhd"}
    seed : int
        Seed of the noise (frame k uses the k-th draws of ``default_rng([seed, 1])``); recorded
        as the ``seed`` metadata. A random layout made with ``random_layout(n, rng=seed)`` thus
        gets one number for its layout and its noise.
    overwrite : bool
        Replace an existing file.
    on_frame : callable, optional
        Called with the frame index after each frame (progress).

    Returns
    -------
    dict
        Summary: ``path``, ``layout``, ``seed``, ``target``, ``n_objects``, ``frames``,
        ``resolution``, ``width``, ``height``, ``size_bytes``, ``timings_ms``
        (``cast``, per-frame ``frames`` list, ``total``).

    Raises
    ------
    ArtifactError
        If the output exists (without ``overwrite``) or its directory does not.
    ConfigError
        For a bad ``frames`` or ``resolution``.
    """
    from ecgrasp import __version__
    from ecgrasp.errors import ConfigError
    from ecgrasp.io.atomic import atomic_output, check_output_path
    from ecgrasp.io.ros2_writer import Ros2McapWriter
    from ecgrasp.simulate.render import cast_view, render_frame

    if frames < 1:
        raise ConfigError(f"frames must be at least 1, got {frames}")
    if resolution not in kinect.RESOLUTIONS:
        raise ConfigError(
            f"resolution must be one of {', '.join(kinect.RESOLUTIONS)}, got {resolution!r}"
        )
    check_output_path(path, overwrite=overwrite)
    t_start = time.perf_counter()
    gen = np.random.default_rng([int(seed), 1])
    topics = kinect.topics_for(resolution)
    frame_id = kinect.optical_frame_for(resolution)
    view = cast_view(scene, resolution=resolution)
    t_cast = time.perf_counter()
    intr = view.intrinsics
    truth = scene_to_dict(scene)
    truth["camera"] = {
        "frame_id": frame_id,
        "resolution": resolution,
        "intrinsics": intr.to_dict(),
        "T_base_from_camera": scene.T_base_from_camera_for(resolution).tolist(),
    }
    frame_ms: list[float] = []
    with (
        atomic_output(path, overwrite=overwrite) as tmp,
        open(tmp, "wb") as f,
        Ros2McapWriter(f, compression="zstd") as w,
    ):
        w.add_metadata(
            SCENE_METADATA,
            {
                "target": scene.target_label,
                "target_id": str(scene.target_id),
                # where the target stands, so a planner can find it even when the detector does
                # not recognise the rendered object (JSON [x, y, z], base frame, metres)
                "target_center_base_m": json.dumps(
                    [round(float(v), 6) for v in scene.centers_base_m[scene.target_id - 1]]
                ),
                "layout": scene.name,
                "seed": str(int(seed)),
                "resolution": resolution,
                "frames": str(frames),
                "generator": f"ecgrasp {__version__} simulate",
            },
        )
        w.write_tf_static(tf_chain(scene), t_ns=EPOCH_NS)
        w.write_json(TRUTH_TOPIC, truth, t_ns=EPOCH_NS, schema_name="ecgrasp.ground_truth")
        for k in range(frames):
            t0 = time.perf_counter()
            t_ns = EPOCH_NS + k * FRAME_PERIOD_NS
            fr = render_frame(scene, resolution=resolution, rng=gen, view=view)
            bgr = np.ascontiguousarray(fr.color_rgb[..., ::-1])
            w.write_image(topics["color"], bgr, encoding="bgr8", t_ns=t_ns, frame_id=frame_id)
            w.write_image(
                topics["depth"],
                depth_to_16uc1(fr.depth_m),
                encoding="16UC1",
                t_ns=t_ns,
                frame_id=frame_id,
            )
            w.write_camera_info(topics["info"], intr, t_ns=t_ns, frame_id=frame_id)
            w.write_image(
                MASK_TOPIC, fr.instance_mask, encoding="mono16", t_ns=t_ns, frame_id=frame_id
            )
            frame_ms.append((time.perf_counter() - t0) * 1000.0)
            if on_frame is not None:
                on_frame(k)
    return {
        "path": os.fspath(path),
        "layout": scene.name,
        "seed": int(seed),
        "target": scene.target_label,
        "target_id": scene.target_id,
        "n_objects": len(scene.objects),
        "frames": frames,
        "resolution": resolution,
        "width": intr.width,
        "height": intr.height,
        "size_bytes": os.path.getsize(path),
        "timings_ms": {
            "cast": (t_cast - t_start) * 1000.0,
            "frames": frame_ms,
            "total": (time.perf_counter() - t_start) * 1000.0,
        },
    }
