"""Ground truth of a simulated log: the scene as JSON, and reading it (and the masks) back.

The JSON payload on ``/ecgrasp/ground_truth`` (one message, schema ``ecgrasp.ground_truth``):

- ``format``: ``"ecgrasp.ground_truth/1"``; ``layout``, ``seed``, ``target_id``, ``target``
  (class label);
- ``frames``: ``base_frame``, ``table`` ("table" frame definition);
- ``T_base_from_table``, ``T_base_from_camera`` (depth optical frame), 4x4 nested lists;
- ``camera``: ``frame_id``, ``resolution``, ``intrinsics``, ``T_base_from_camera`` of the images
  actually recorded (for ``qhd`` the colour optical frame);
- ``workspace_table_m``, ``workspace_base_m``: [xmin, ymin, xmax, ymax];
- ``table``: ``extent_table_m``, ``thickness_m``, ``floor_z_table_m``, ``color_rgb``;
- ``objects``: per object ``id``, ``label``, ``shape``, ``yaw_rad``, ``size_m`` [l, w, h],
  ``height_m``, ``center_table_m`` / ``center_base_m`` ([x, y, z], z = height / 2 above the
  table), ``corners_table_m`` (footprint rectangle, CCW), ``color_rgb``, ``interferes``
  (centre within :data:`~ecgrasp.place.dt.DT_M` of the target's; false for the target).
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from typing import Any

import numpy as np

from ecgrasp.errors import LogReadError
from ecgrasp.io.topics import SCENE_METADATA
from ecgrasp.place.dt import DT_M
from ecgrasp.simulate.scene import Scene, SceneObject
from ecgrasp.transforms import apply_transform

FORMAT = "ecgrasp.ground_truth/1"
TRUTH_TOPIC = "/ecgrasp/ground_truth"
MASK_TOPIC = "/ecgrasp/ground_truth/instance_mask"


def scene_to_dict(scene: Scene, *, dt_m: float | None = None) -> dict[str, Any]:
    """The ground-truth payload of a scene (see the module docstring)."""
    dt = DT_M if dt_m is None else dt_m
    target_xy = scene.target.center_xy_table_m
    objects = []
    for o in scene.objects:
        c_table = o.center_table_m
        objects.append(
            {
                "id": o.id,
                "label": o.label,
                "shape": o.shape,
                "yaw_rad": o.yaw_rad,
                "size_m": list(o.size_m),
                "height_m": o.height_m,
                "center_table_m": c_table.tolist(),
                "center_base_m": apply_transform(scene.T_base_from_table, c_table).tolist(),
                "corners_table_m": o.footprint().corners_m().tolist(),
                "color_rgb": list(o.color_rgb),
                "interferes": o.id != scene.target_id
                and math.dist(o.center_xy_table_m, target_xy) < dt,
            }
        )
    x0, y0, x1, y1 = scene.table_extent_table_m
    return {
        "format": FORMAT,
        "layout": scene.name,
        "seed": scene.seed,
        "target_id": scene.target_id,
        "target": scene.target_label,
        "dt_m": dt,
        "frames": {
            "base_frame": "base_link",
            "table": "Z up, XY parallel to base, origin under base",
        },
        "T_base_from_table": scene.T_base_from_table.tolist(),
        "T_base_from_camera": scene.T_base_from_camera.tolist(),
        "workspace_table_m": list(scene.workspace_table_m),
        "workspace_base_m": list(scene.workspace_base_m),
        "table": {
            "extent_table_m": [x0, y0, x1, y1],
            "thickness_m": scene.table_thickness_m,
            "floor_z_table_m": scene.floor_z_table_m,
            "color_rgb": list(scene.table_color_rgb),
            "floor_color_rgb": list(scene.floor_color_rgb),
        },
        "objects": objects,
    }


def scene_from_dict(d: dict[str, Any]) -> Scene:
    """Rebuild the :class:`Scene` of a ground-truth payload."""
    objects = tuple(
        SceneObject(
            id=int(o["id"]),
            label=o["label"],
            shape=o["shape"],
            center_xy_table_m=tuple(o["center_table_m"][:2]),
            yaw_rad=float(o["yaw_rad"]),
            size_m=tuple(o["size_m"]),
            color_rgb=tuple(o["color_rgb"]),
        )
        for o in d["objects"]
    )
    t = d["table"]
    return Scene(
        name=d["layout"],
        seed=d.get("seed"),
        objects=objects,
        target_id=int(d["target_id"]),
        T_base_from_table=np.array(d["T_base_from_table"]),
        T_base_from_camera=np.array(d["T_base_from_camera"]),
        workspace_table_m=tuple(d["workspace_table_m"]),
        table_extent_table_m=tuple(t["extent_table_m"]),
        table_thickness_m=float(t["thickness_m"]),
        floor_z_table_m=float(t["floor_z_table_m"]),
        table_color_rgb=tuple(t["color_rgb"]),
        floor_color_rgb=tuple(t["floor_color_rgb"]),
    )


@dataclass(frozen=True, eq=False)
class GroundTruth:
    """The truth stored in a simulated log.

    Attributes
    ----------
    scene : Scene
        The simulated scene.
    payload : dict
        The raw ``/ecgrasp/ground_truth`` JSON (adds ``camera``: frame, resolution, intrinsics).
    metadata : dict of str to str
        The ``ecgrasp.scene`` metadata record (``target``, ``layout``, ``seed``, ...).
    instance_masks : list of (int, ndarray)
        Per frame ``(log_time_ns, mask)``, mask (H, W) uint16: object id, 0 = table/background.
    """

    scene: Scene
    payload: dict
    metadata: dict
    instance_masks: list


def read_ground_truth(path: str | os.PathLike, *, masks: bool = True) -> GroundTruth:
    """Read the ground truth of a log written by ``ecgrasp simulate``.

    Raises
    ------
    LogReadError
        If the file is missing, not an MCAP, or has no ``/ecgrasp/ground_truth`` channel.
    """
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    p = os.fspath(path)
    if not os.path.isfile(p):
        raise LogReadError(f"{p} does not exist or is not a file")
    payload = None
    mask_list: list[tuple[int, np.ndarray]] = []
    metadata: dict[str, str] = {}
    try:
        with open(p, "rb") as f:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            for rec in reader.iter_metadata():
                if rec.name == SCENE_METADATA:
                    metadata = dict(rec.metadata)
            for _schema, _channel, message in reader.iter_messages(topics=[TRUTH_TOPIC]):
                payload = json.loads(message.data)
                break
            if masks and payload is not None:
                for _s, _c, message, msg in reader.iter_decoded_messages(topics=[MASK_TOPIC]):
                    mask_list.append((message.log_time, _mask_array(msg, p)))
    except LogReadError:
        raise
    except Exception as err:
        raise LogReadError(
            f"{p} is not a readable MCAP file ({type(err).__name__}: {err})"
        ) from err
    if payload is None:
        raise LogReadError(
            f"{p} has no {TRUTH_TOPIC} channel; only logs written by 'ecgrasp simulate' carry "
            "ground truth"
        )
    return GroundTruth(scene_from_dict(payload), payload, metadata, mask_list)


def _mask_array(msg: Any, path: str) -> np.ndarray:
    """(H, W) uint16 array of a decoded ``sensor_msgs/Image`` in mono16 / 16UC1."""
    if msg.encoding not in ("mono16", "16UC1"):
        raise LogReadError(f"{path}: instance mask has encoding {msg.encoding}, expected mono16")
    dtype = ">u2" if msg.is_bigendian else "<u2"
    arr = np.frombuffer(bytes(msg.data), dtype=dtype).reshape(msg.height, msg.step // 2)
    return arr[:, : msg.width].astype(np.uint16)
