"""Tiny synthetic data for the viz tests: one box on a table, seen by a small pinhole camera."""

from __future__ import annotations

import math

import numpy as np

from ecgrasp.camera import CameraIntrinsics, RGBDFrame
from ecgrasp.io.artifact import Artifact, ArtifactFrame
from ecgrasp.transforms import invert_transform, make_transform

INTR = CameraIntrinsics(width=64, height=48, fx=60.0, fy=60.0, cx=31.5, cy=23.5)
T0_NS = 1_700_000_000_000_000_000
DT_NS = 33_000_000

# The box: centre (x, y) 0.05, 0.02 in the table frame, yaw 30 deg, 0.12 x 0.06 x 0.08 m.
BOX_CENTER = np.array([0.05, 0.02])
BOX_YAW = math.radians(30.0)
BOX_SIZE = np.array([0.12, 0.06, 0.08])


def camera_pose() -> np.ndarray:
    """T_table_from_camera: camera 0.5 m behind and 0.6 m above the origin, looking at it."""
    eye = np.array([0.0, -0.5, 0.6])
    fwd = -eye / np.linalg.norm(eye)
    right = np.cross(fwd, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    down = np.cross(fwd, right)
    R = np.stack([right, down, fwd], axis=1)
    return make_transform(R, eye)


def render() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(color_rgb, depth_m, labels) of the box top on the table (box sides ignored)."""
    T = camera_pose()
    R, t = T[:3, :3], T[:3, 3]
    u, v = np.meshgrid(np.arange(INTR.width), np.arange(INTR.height))
    rays_cam = np.stack(
        [(u - INTR.cx) / INTR.fx, (v - INTR.cy) / INTR.fy, np.ones_like(u, dtype=float)], -1
    )
    rays = rays_cam @ R.T
    depth = np.full(u.shape, np.nan)
    labels = np.zeros(u.shape, np.int32)
    c, s = math.cos(BOX_YAW), math.sin(BOX_YAW)
    for z_plane, is_box in ((0.0, False), (BOX_SIZE[2], True)):
        lam = (z_plane - t[2]) / rays[..., 2]  # depth along the optical axis (ray z_cam = 1)
        p = t + rays * lam[..., None]
        if is_box:
            d = p[..., :2] - BOX_CENTER
            lu, lv = c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1]
            hit = (np.abs(lu) <= BOX_SIZE[0] / 2) & (np.abs(lv) <= BOX_SIZE[1] / 2) & (lam > 0)
            depth[hit] = lam[hit]
            labels[hit] = 1
        else:
            ok = lam > 0
            depth[ok] = lam[ok]
    color = np.zeros((*u.shape, 3), np.uint8)
    color[...] = (180, 170, 160)
    color[labels == 1] = (200, 40, 40)
    return color, depth.astype(np.float32), labels


def rgbd_frames(n: int = 2, *, with_extrinsics: bool = False) -> list[RGBDFrame]:
    color, depth, _ = render()
    T_base_from_camera = camera_pose() if with_extrinsics else None
    return [
        RGBDFrame(
            index=k,
            log_time_ns=T0_NS + k * DT_NS,
            color_rgb=color,
            depth_m=depth,
            intrinsics=INTR,
            camera_frame_id="cam_optical",
            T_base_from_camera=T_base_from_camera,
        )
        for k in range(n)
    ]


def box_corners() -> np.ndarray:
    c, s = math.cos(BOX_YAW), math.sin(BOX_YAW)
    hl, hw = BOX_SIZE[0] / 2, BOX_SIZE[1] / 2
    local = np.array([[hl, hw], [-hl, hw], [-hl, -hw], [hl, -hw]])
    R = np.array([[c, -s], [s, c]])
    return BOX_CENTER + local @ R.T


def objects_table() -> dict[str, np.ndarray]:
    """Contract item 4 columns for the box (id 1) and a second, clustered object (id 2)."""
    ids = np.array([1, 2], np.int32)
    centers = np.array([[*BOX_CENTER, BOX_SIZE[2] / 2], [-0.15, 0.10, 0.03]])
    yaws = np.array([BOX_YAW, 0.0])
    sizes = np.array([BOX_SIZE, [0.05, 0.05, 0.06]])
    corners2 = np.array([[0.025, 0.025], [-0.025, 0.025], [-0.025, -0.025], [0.025, -0.025]])
    corners2 = corners2 + centers[1, :2]
    return {
        "id": ids,
        "label": np.array(["cup", "unknown"]),
        "source": np.array(["detected", "clustered"]),
        "score": np.array([0.9, np.nan], np.float32),
        "point_count": np.array([120, 40], np.int32),
        "center_table_m": centers,
        "center_base_m": np.full((2, 3), np.nan),
        "yaw_rad": yaws,
        "size_m": sizes,
        "corners_table_m": np.stack([box_corners(), corners2]),
        "ellipse_center_m": centers[:, :2].copy(),
        "ellipse_semi_axes_m": math.sqrt(2.0) * sizes[:, :2] / 2,
        "ellipse_yaw_rad": yaws.copy(),
    }


def objects_artifact(n_frames: int = 2) -> Artifact:
    _, _, labels = render()
    frames = []
    for k in range(n_frames):
        frames.append(
            ArtifactFrame(
                index=k,
                log_time_ns=T0_NS + k * DT_NS,
                meta={
                    "status": "ok",
                    "reason": None,
                    "T_table_from_camera": camera_pose().tolist(),
                    "T_base_from_table": None,
                    "plane_camera": [0.0, 0.0, -1.0, 1.0],
                    "workspace_table_m": [-0.3, -0.2, 0.3, 0.25],
                    "intrinsics": INTR.to_dict(),
                    "source_log": "scene.mcap",
                    "timings_ms": {},
                },
                tables={"objects": objects_table()},
                arrays={"labels": labels},
            )
        )
    return Artifact(stage="fit-ellipses", provenance={"stage": "fit-ellipses"}, frames=frames)


def detections_artifact(n_frames: int = 2, *, empty_frame: int | None = None) -> Artifact:
    frames = []
    for k in range(n_frames):
        if k == empty_frame:
            tab = {
                "box_xyxy_px": np.zeros((0, 4), np.float32),
                "label": np.zeros(0, dtype="<U1"),
                "coco_id": np.zeros(0, np.int32),
                "score": np.zeros(0, np.float32),
            }
        else:
            tab = {
                "box_xyxy_px": np.array([[20, 10, 40, 30], [5, 5, 15, 12]], np.float32),
                "label": np.array(["cup", "apple"]),
                "coco_id": np.array([47, 53], np.int32),
                "score": np.array([0.91, 0.55], np.float32),
            }
        frames.append(
            ArtifactFrame(
                index=k,
                log_time_ns=T0_NS + k * DT_NS,
                meta={"image_width": 64, "image_height": 48, "status": "ok", "timings_ms": {}},
                tables={"detections": tab},
            )
        )
    return Artifact(stage="detect", provenance={"stage": "detect"}, frames=frames)


def plan_dict() -> dict:
    T = camera_pose()
    return {
        "schema": "ecgrasp.plan/1",
        "status": "ok",
        "source": {"log": "scene.mcap", "frame_index": 1, "log_time_ns": T0_NS + DT_NS},
        "frames": {"T_base_from_table": None, "T_table_from_camera": T.tolist()},
        "target_id": 2,
        "objects": [
            {
                "id": 1,
                "label": "cup",
                "source": "detected",
                "score": 0.9,
                "center_table_m": [*BOX_CENTER, BOX_SIZE[2] / 2],
                "center_base_m": None,
                "yaw_rad": BOX_YAW,
                "size_m": BOX_SIZE.tolist(),
                "ellipse": {
                    "center_m": BOX_CENTER.tolist(),
                    "semi_axes_m": (math.sqrt(2.0) * BOX_SIZE[:2] / 2).tolist(),
                    "yaw_rad": BOX_YAW,
                },
                "interference": True,
                "distance_to_target_m": 0.22,
            },
            {
                "id": 2,
                "label": "unknown",
                "source": "clustered",
                "score": None,
                "center_table_m": [-0.15, 0.10, 0.03],
                "center_base_m": None,
                "yaw_rad": 0.0,
                "size_m": [0.05, 0.05, 0.06],
                "ellipse": {
                    "center_m": [-0.15, 0.10],
                    "semi_axes_m": [0.035, 0.035],
                    "yaw_rad": 0.0,
                },
                "interference": False,
                "distance_to_target_m": 0.0,
            },
        ],
        "moves": [
            {
                "step": 1,
                "object_id": 1,
                "pick": {
                    "center_table_m": [*BOX_CENTER, BOX_SIZE[2] / 2],
                    "center_base_m": None,
                    "yaw_rad": BOX_YAW,
                    "grasp_width_m": 0.06,
                },
                "place": {
                    "center_table_m": [0.20, -0.10, BOX_SIZE[2] / 2],
                    "center_base_m": None,
                    "yaw_rad": BOX_YAW,
                },
                "field_value": 0.42,
                "clearance_m": 0.05,
            }
        ],
        "grasp": {
            "object_id": 2,
            "center_table_m": [-0.15, 0.10, 0.03],
            "center_base_m": None,
            "yaw_rad": 0.0,
            "grasp_width_m": 0.05,
        },
        "reason": None,
        "parameters": {},
        "timings_ms": {"total": 3.2},
    }


def field_grid() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(values (H, W), x_m (W,), y_m (H,), true minimum (2,)): a paraboloid with a known minimum."""
    x = np.linspace(-0.3, 0.3, 61)
    y = np.linspace(-0.2, 0.25, 46)
    m = np.array([0.12, -0.08])
    X, Y = np.meshgrid(x, y)
    return (X - m[0]) ** 2 + 2.0 * (Y - m[1]) ** 2, x, y, m


__all__ = ["invert_transform"]
