"""ROS 2 message definitions (``.msg`` text, with dependencies) for the types ecgrasp writes.

The text is in the concatenated form that rosbag2 stores in MCAP schemas (``ros2msg``
encoding): the top-level definition, then each dependency after a ``MSG: pkg/Type`` separator.
"""

from __future__ import annotations

_SEP = "=" * 80

_TIME = "int32 sec\nuint32 nanosec"
_HEADER = "builtin_interfaces/Time stamp\nstring frame_id"


def _join(top: str, *deps: tuple[str, str]) -> str:
    parts = [top]
    for name, text in deps:
        parts.append(f"{_SEP}\nMSG: {name}\n{text}")
    return "\n".join(parts) + "\n"


IMAGE = _join(
    "std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\n"
    "uint8 is_bigendian\nuint32 step\nuint8[] data",
    ("std_msgs/Header", _HEADER),
    ("builtin_interfaces/Time", _TIME),
)

COMPRESSED_IMAGE = _join(
    "std_msgs/Header header\nstring format\nuint8[] data",
    ("std_msgs/Header", _HEADER),
    ("builtin_interfaces/Time", _TIME),
)

CAMERA_INFO = _join(
    "std_msgs/Header header\nuint32 height\nuint32 width\nstring distortion_model\n"
    "float64[] d\nfloat64[9] k\nfloat64[9] r\nfloat64[12] p\nuint32 binning_x\n"
    "uint32 binning_y\nsensor_msgs/RegionOfInterest roi",
    ("std_msgs/Header", _HEADER),
    ("builtin_interfaces/Time", _TIME),
    (
        "sensor_msgs/RegionOfInterest",
        "uint32 x_offset\nuint32 y_offset\nuint32 height\nuint32 width\nbool do_rectify",
    ),
)

TF_MESSAGE = _join(
    "geometry_msgs/TransformStamped[] transforms",
    (
        "geometry_msgs/TransformStamped",
        "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/Transform transform",
    ),
    ("std_msgs/Header", _HEADER),
    ("builtin_interfaces/Time", _TIME),
    (
        "geometry_msgs/Transform",
        "geometry_msgs/Vector3 translation\ngeometry_msgs/Quaternion rotation",
    ),
    ("geometry_msgs/Vector3", "float64 x\nfloat64 y\nfloat64 z"),
    ("geometry_msgs/Quaternion", "float64 x\nfloat64 y\nfloat64 z\nfloat64 w"),
)

MSGDEFS = {
    "sensor_msgs/msg/Image": IMAGE,
    "sensor_msgs/msg/CompressedImage": COMPRESSED_IMAGE,
    "sensor_msgs/msg/CameraInfo": CAMERA_INFO,
    "tf2_msgs/msg/TFMessage": TF_MESSAGE,
}
