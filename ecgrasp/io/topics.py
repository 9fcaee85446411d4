"""Find the colour / depth / camera-info topics of an RGB-D camera in a log.

Presets cover the drivers ecgrasp's users record with (any namespace prefix is allowed):

- iai_kinect2: ``<ns>/{sd,qhd,hd}/image_color_rect`` + ``image_depth_rect`` + ``camera_info``
  (``sd`` preferred when several resolutions are recorded: it is the native depth grid);
- Azure Kinect ROS driver: ``<ns>rgb/image_raw`` + ``<ns>depth_to_rgb/image_raw`` +
  ``<ns>rgb/camera_info``;
- RealSense: ``<ns>/color/image_raw`` + ``<ns>/aligned_depth_to_color/image_raw`` (+ either
  camera_info), with ``<ns>`` = ``/camera`` (ROS 1, old ROS 2) or ``/camera/camera`` (new ROS 2);
- OpenNI (Kinect v1, Primesense): ``<ns>/rgb/image_rect_color`` (or ``image_raw``) +
  ``<ns>/depth_registered/...`` (``image_raw``, ``image_rect_raw``, ``hw_registered/...``);
- the image_transport ``/compressed`` and ``/compressedDepth`` variants of each image topic.

When no preset matches, a log with exactly one colour and one depth stream is taken as is.
Topics under ``/ecgrasp/`` (simulator ground truth, artifacts) are never camera streams.
"""

from __future__ import annotations

from dataclasses import dataclass

IMAGE_TYPES = ("sensor_msgs/msg/Image", "sensor_msgs/msg/CompressedImage")
CAMERA_INFO_TYPE = "sensor_msgs/msg/CameraInfo"
RESERVED_PREFIX = "/ecgrasp/"
#: The metadata record in which logs written by ecgrasp (``ecgrasp simulate``) carry their
#: scene: ``target``, ``target_center_base_m``; ``place LOG`` reads its target from it
SCENE_METADATA = "ecgrasp.scene"

# Suffixes that image_transport appends to a base image topic.
_TRANSPORT_SUFFIXES = ("/compressedDepth", "/compressed")


@dataclass(frozen=True)
class Preset:
    """A (colour, depth, info) suffix triple recorded by one driver; depth is registered."""

    name: str
    color: str
    depth: str
    infos: tuple[str, ...]


PRESETS: tuple[Preset, ...] = (
    *(
        Preset(
            f"iai_kinect2 {res}",
            f"/{res}/image_color_rect",
            f"/{res}/image_depth_rect",
            (f"/{res}/camera_info",),
        )
        for res in ("sd", "qhd", "hd")
    ),
    Preset(
        "Azure Kinect",
        "rgb/image_raw",
        "depth_to_rgb/image_raw",
        ("rgb/camera_info", "depth_to_rgb/camera_info"),
    ),
    Preset(
        "RealSense",
        "/color/image_raw",
        "/aligned_depth_to_color/image_raw",
        ("/color/camera_info", "/aligned_depth_to_color/camera_info"),
    ),
    # openni_launch / openni2_launch (Kinect v1, Primesense, Xtion) with depth registration on.
    *(
        Preset("OpenNI", color, depth, ("/rgb/camera_info", "/depth_registered/camera_info"))
        for color in ("/rgb/image_rect_color", "/rgb/image_raw")
        for depth in (
            "/depth_registered/image_raw",
            "/depth_registered/image_rect_raw",
            "/depth_registered/hw_registered/image_rect_raw",
            "/depth_registered/sw_registered/image_rect_raw",
            "/depth_registered/image_rect",
        )
    ),
)

# Substrings of depth topics that promise registration to the colour camera.
REGISTERED_HINTS = ("aligned_depth_to_color", "depth_to_rgb", "image_depth_rect", "registered")

RECORD_HINT = (
    "record a depth topic registered to the colour camera, e.g. "
    "/camera/aligned_depth_to_color/image_raw (RealSense), depth_to_rgb/image_raw "
    "(Azure Kinect) or /kinect2/sd/image_depth_rect (iai_kinect2), or name the topics with "
    "--color-topic/--depth-topic"
)


def base_topic(topic: str) -> str:
    """The image topic without an image_transport suffix (``/compressed``, ...)."""
    for suffix in _TRANSPORT_SUFFIXES:
        if topic.endswith(suffix):
            return topic[: -len(suffix)]
    return topic


def is_camera_topic(topic: str) -> bool:
    """False for ecgrasp's own channels, which are never taken as camera streams."""
    return not topic.startswith(RESERVED_PREFIX)


@dataclass(frozen=True)
class Selection:
    """The chosen streams and how they were found."""

    color: str
    depth: str
    info: str | None
    preset: str | None  # preset name, "options" or "single pair"
    notes: tuple[str, ...] = ()


def _with_base(bases: dict[str, list[str]], base: str) -> str | None:
    """The recorded topic of a base topic, preferring raw over compressed variants."""
    topics = bases.get(base)
    if not topics:
        return None
    return sorted(topics, key=lambda t: (t != base, t))[0]


def _info_for(
    infos: list[str], *, prefix: str, preset: Preset | None, color: str, depth: str
) -> str | None:
    if preset is not None:
        for suffix in preset.infos:
            if prefix + suffix in infos:
                return prefix + suffix
    for image in (depth, color):
        ns = base_topic(image).rsplit("/", 1)[0]
        if f"{ns}/camera_info" in infos:
            return f"{ns}/camera_info"
    if len(infos) == 1:
        return infos[0]
    return None


def select_topics(
    roles: dict[str, str],
    info_topics: list[str],
    *,
    color_topic: str | None = None,
    depth_topic: str | None = None,
    info_topic: str | None = None,
) -> Selection | str:
    """Choose the colour, depth and camera-info topics.

    Parameters
    ----------
    roles : dict of str to str
        Every camera image topic of the log mapped to ``"color"`` or ``"depth"`` (from its
        encoding / format).
    info_topics : list of str
        The ``sensor_msgs/CameraInfo`` topics.
    color_topic, depth_topic, info_topic : str, optional
        User choices; they win over presets (their existence is checked by the caller).

    Returns
    -------
    Selection, or str
        The selection, or the reason none was possible (``"no depth"`` / ``"no color"`` /
        ``"ambiguous"``), which the caller turns into a message listing the topics.
    """
    bases: dict[str, list[str]] = {}
    for topic in roles:
        bases.setdefault(base_topic(topic), []).append(topic)
    infos = sorted(info_topics)
    notes: list[str] = []

    # Presets, in priority order; several matching prefixes (cameras) -> first, with a note.
    for preset in PRESETS:
        matches = []
        for base in sorted(bases):
            if not base.endswith(preset.color):
                continue
            prefix = base[: len(base) - len(preset.color)]
            color = _with_base(bases, base)
            depth = _with_base(bases, prefix + preset.depth)
            if depth is None or color is None:
                continue
            if color_topic is not None and color != color_topic:
                continue
            if depth_topic is not None and depth != depth_topic:
                continue
            matches.append((prefix, color, depth))
        if matches:
            prefix, color, depth = matches[0]
            if len(matches) > 1:
                others = ", ".join(m[1] for m in matches[1:])
                notes.append(
                    f"several {preset.name} cameras found; using {color} (others: {others}); "
                    "choose with --color-topic/--depth-topic"
                )
            info = info_topic or _info_for(
                infos, prefix=prefix, preset=preset, color=color, depth=depth
            )
            return Selection(color, depth, info, preset.name, tuple(notes))

    colors = sorted(t for t, r in roles.items() if r == "color")
    depths = sorted(t for t, r in roles.items() if r == "depth")
    if color_topic is None:
        colors_raw = {_with_base(bases, base_topic(t)) for t in colors}
        colors = sorted(c for c in colors_raw if c is not None and roles.get(c) == "color")
    if depth_topic is None:
        depths_raw = {_with_base(bases, base_topic(t)) for t in depths}
        depths = sorted(d for d in depths_raw if d is not None and roles.get(d) == "depth")
    color = color_topic or (colors[0] if len(colors) == 1 else None)
    depth = depth_topic or (depths[0] if len(depths) == 1 else None)
    if depth is None:
        return "no depth" if not depths else "ambiguous"
    if color is None:
        return "no color" if not colors else "ambiguous"
    info = info_topic or _info_for(infos, prefix="", preset=None, color=color, depth=depth)
    how = "options" if (color_topic or depth_topic) else "single pair"
    return Selection(color, depth, info, how, tuple(notes))
