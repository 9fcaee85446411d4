"""Camera extrinsics: chain a ``/tf_static`` tree, or read a ``T_base_from_camera`` file.

Also parses user-given intrinsics (``--intrinsics``), the other calibration a log may lack.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

import numpy as np

from ecgrasp.camera import CameraIntrinsics
from ecgrasp.errors import ConfigError
from ecgrasp.transforms import make_transform, quaternion_to_matrix

# Frames tried, in order, as "the robot base" on the path from the tree's root to the camera.
BASE_FRAMES = ("base_link", "base", "world")

# Tolerance on R^T R = I for hand-written files (6 printed digits give ~1e-6 errors).
RIGID_TOL = 1e-4


def check_rigid(T: np.ndarray, *, what: str) -> np.ndarray:
    """Validate a (4, 4) rigid transform (rotation + translation, metres); returns float64."""
    try:
        M = np.asarray(T, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise ConfigError(f"{what} is not a 4x4 matrix of numbers") from err
    if M.shape != (4, 4):
        raise ConfigError(f"{what} must be a 4x4 matrix, got shape {M.shape}")
    if not np.all(np.isfinite(M)):
        raise ConfigError(f"{what} contains non-finite values")
    if not np.allclose(M[3], [0.0, 0.0, 0.0, 1.0], atol=1e-9):
        raise ConfigError(f"{what} must have a last row 0 0 0 1, got {M[3].tolist()}")
    R = M[:3, :3]
    err = float(np.abs(R.T @ R - np.eye(3)).max())
    if err > RIGID_TOL or np.linalg.det(R) < 0:
        raise ConfigError(
            f"{what} is not rigid: its rotation part is not orthonormal with det +1 "
            f"(max |R^T R - I| = {err:.2g}); give a rotation + translation in metres"
        )
    return M


def _load_structured(path: Path, *, what: str) -> object:
    """The YAML or JSON in a calibration file (a regular file, at most 1 MiB)."""
    from ecgrasp.io.input_path import check_input_path
    from ecgrasp.io.structured_text import load_json, load_yaml, read_text_bounded

    check_input_path(
        path, what=what, accepts="a YAML or JSON file", error=ConfigError, directory=False
    )
    text = read_text_bounded(path, max_bytes=2**20, error=ConfigError, what=what)
    if path.suffix.lower() == ".json":
        return load_json(text, error=ConfigError, what=f"{what} {path}")
    return load_yaml(text, error=ConfigError, what=f"{what} {path}")  # JSON is YAML too


def load_extrinsics(path: str | Path) -> np.ndarray:
    """Read a ``T_base_from_camera`` file (YAML or JSON).

    The file holds either the bare 4x4 matrix (list of 4 rows) or a mapping whose key
    ``T_base_from_camera`` holds it (rows, or 16 numbers row-major). Translation in metres.

    Returns
    -------
    ndarray, (4, 4) float64
        Robot base from camera optical frame, validated rigid.
    """
    p = Path(path)
    data = _load_structured(p, what="extrinsics file")
    if isinstance(data, dict):
        if "T_base_from_camera" not in data:
            raise ConfigError(
                f"{p} has no key 'T_base_from_camera' (keys: {', '.join(map(str, data))})"
            )
        data = data["T_base_from_camera"]
    arr = data
    if isinstance(arr, list) and len(arr) == 16 and not isinstance(arr[0], list):
        arr = [arr[0:4], arr[4:8], arr[8:12], arr[12:16]]
    return check_rigid(arr, what=f"T_base_from_camera in {p}")


def parse_intrinsics(spec: str) -> CameraIntrinsics:
    """Intrinsics from ``"fx,fy,cx,cy[,width,height]"`` or a YAML/JSON file.

    A file holds ``fx, fy, cx, cy`` (and optionally ``width, height``) as keys, or a ROS
    ``camera_info`` YAML (``camera_matrix: {data: [9 numbers]}``, ``image_width``,
    ``image_height``). Width and height 0 mean "the depth image's size".
    """
    p = Path(spec)
    if p.suffix.lower() in (".json", ".yaml", ".yml") or p.is_file():
        d = _load_structured(p, what="intrinsics file")
        if not isinstance(d, dict):
            raise ConfigError(f"{p} must hold a mapping with fx, fy, cx, cy")
        if "camera_matrix" in d:
            k = list(d["camera_matrix"].get("data", []))
            if len(k) != 9:
                raise ConfigError(f"{p}: camera_matrix.data must have 9 numbers")
            vals = [k[0], k[4], k[2], k[5], d.get("image_width", 0), d.get("image_height", 0)]
        else:
            missing = [key for key in ("fx", "fy", "cx", "cy") if key not in d]
            if missing:
                raise ConfigError(f"{p} lacks {', '.join(missing)}")
            vals = [d["fx"], d["fy"], d["cx"], d["cy"], d.get("width", 0), d.get("height", 0)]
    else:
        parts = [s.strip() for s in spec.split(",")]
        if len(parts) not in (4, 6):
            raise ConfigError(
                f"--intrinsics {spec!r}: expected fx,fy,cx,cy[,width,height] or a YAML/JSON file"
            )
        vals = parts
    try:
        fx, fy, cx, cy = (float(v) for v in vals[:4])
        width, height = (int(v) for v in (vals[4:6] if len(vals) == 6 else (0, 0)))
    except (TypeError, ValueError) as err:
        raise ConfigError(f"intrinsics {spec!r} are not numbers") from err
    if not (fx > 0 and fy > 0 and np.isfinite([fx, fy, cx, cy]).all()):
        raise ConfigError(f"intrinsics {spec!r}: fx and fy must be positive and finite")
    return CameraIntrinsics(width=width, height=height, fx=fx, fy=fy, cx=cx, cy=cy)


def transform_from_msg(transform: object) -> np.ndarray:
    """(4, 4) T_parent_from_child of a ``geometry_msgs/Transform`` (ROS 1 or 2 object)."""
    t = transform.translation  # type: ignore[attr-defined]
    q = transform.rotation  # type: ignore[attr-defined]
    R = quaternion_to_matrix(float(q.x), float(q.y), float(q.z), float(q.w))
    return make_transform(R, np.array([float(t.x), float(t.y), float(t.z)]))


def chain_static_tf(
    edges: Iterable[tuple[str, str, np.ndarray]],
    camera_frame: str,
    *,
    base_frame: str | None = None,
) -> tuple[str, np.ndarray] | None:
    """Chain a static TF tree from a base frame down to ``camera_frame``.

    Parameters
    ----------
    edges : iterable of (parent, child, T_parent_from_child (4, 4))
        Every static transform of the log (later ones replace earlier ones for the same child).
    camera_frame : str
        The depth camera's optical frame (the images' ``header.frame_id``).
    base_frame : str, optional
        The frame to express the camera in; default: the first of :data:`BASE_FRAMES` among the
        camera's ancestors, else the root of its tree.

    Returns
    -------
    (base_frame, T_base_from_camera (4, 4) float64), or None when the camera is not in the tree
    (or ``base_frame`` is not one of its ancestors).
    """
    parent_of: dict[str, tuple[str, np.ndarray]] = {}
    for parent, child, T in edges:
        parent_of[child.lstrip("/")] = (parent.lstrip("/"), np.asarray(T, dtype=np.float64))
    frame = camera_frame.lstrip("/")
    if not frame or frame not in parent_of:
        return None
    # Walk up: ancestors[k] = (frame name, T_frame_from_camera).
    ancestors: list[tuple[str, np.ndarray]] = [(frame, np.eye(4))]
    seen = {frame}
    while frame in parent_of:
        parent, T_parent_from_frame = parent_of[frame]
        if parent in seen:  # a cycle: stop at the last sane frame
            break
        with np.errstate(invalid="ignore", over="ignore"):  # non-finite: check_rigid says so
            ancestors.append((parent, T_parent_from_frame @ ancestors[-1][1]))
        seen.add(parent)
        frame = parent
    names = [name for name, _ in ancestors]
    if base_frame is not None:
        wanted = base_frame.lstrip("/")
        if wanted not in names[1:]:
            return None
        return wanted, ancestors[names.index(wanted)][1]
    for candidate in BASE_FRAMES:
        if candidate in names[1:]:
            return candidate, ancestors[names.index(candidate)][1]
    return ancestors[-1][0], ancestors[-1][1]
