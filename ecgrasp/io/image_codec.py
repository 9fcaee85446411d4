"""Decode ROS image messages into numpy arrays: a table-driven codec, no per-pixel Python.

Two message kinds arrive here, already deserialised into their fields:

- ``sensor_msgs/Image`` — raw rows; :data:`ENCODINGS` maps its ``encoding`` to the element
  dtype, the channel count, the role (colour or depth) and the depth scale to metres. ``step``
  (row stride, possibly padded) and ``is_bigendian`` are honoured.
- ``sensor_msgs/CompressedImage`` — JPEG/PNG colour, PNG/TIFF depth (iai_kinect2 publishes plain
  16-bit TIFF/PNG), and image_transport's ``compressedDepth`` (a 12-byte header — int32 format,
  two float32 quantisation parameters — then a PNG of either raw 16UC1 millimetres or 32FC1
  inverse depth).

Every size is checked against the bytes actually present, and against :data:`MAX_SIDE_PX` /
:data:`MAX_PIXELS`, *before* anything is allocated, so a corrupt header claiming a
100000x100000 image fails with a message instead of exhausting memory.

Outputs: colour is ``(H, W, 3) uint8`` RGB (mono replicated), depth is ``(H, W) float32`` metres
with NaN where the sensor had no reading (0, negative or non-finite).
"""

from __future__ import annotations

import struct
from typing import NamedTuple

import numpy as np

from ecgrasp.errors import LogReadError

# Larger than any RGB-D camera (Kinect v2 HD is 1920x1080, Azure Kinect 4096x3072).
MAX_SIDE_PX = 16384
MAX_PIXELS = 8192 * 8192
#: Default per-image budget of a log's frames, pixels: the largest frame of a supported sensor
#: (Azure Kinect colour, 4096 x 3072 = 12.6 Mpx) with 7 % to spare; a plan on a frame this
#: size peaks at about 1.35 GB (~86 bytes a pixel over a 180 MB base). ``[reader]
#: max_image_pixels`` in the configuration changes it.
DEFAULT_MAX_IMAGE_PIXELS = 13_500_000


class Encoding(NamedTuple):
    """How one ``sensor_msgs/Image`` encoding is laid out and what it means."""

    dtype: str  # numpy element type, without byte order ("u1", "u2", "f4")
    channels: int
    role: str  # "color" or "depth"
    depth_scale_m: float = 1.0  # metres per stored unit (depth only)


ENCODINGS: dict[str, Encoding] = {
    "rgb8": Encoding("u1", 3, "color"),
    "bgr8": Encoding("u1", 3, "color"),
    "rgba8": Encoding("u1", 4, "color"),
    "bgra8": Encoding("u1", 4, "color"),
    "mono8": Encoding("u1", 1, "color"),
    "8UC1": Encoding("u1", 1, "color"),
    "8UC3": Encoding("u1", 3, "color"),  # OpenCV convention: BGR
    "16UC1": Encoding("u2", 1, "depth", 1e-3),  # millimetres (REP 118)
    "mono16": Encoding("u2", 1, "depth", 1e-3),
    "32FC1": Encoding("f4", 1, "depth", 1.0),  # metres (REP 118)
}

# compressed_depth_image_transport's ConfigHeader: int32 format + float32 depthParam[2].
_COMPRESSED_DEPTH_HEADER = struct.Struct("<iff")
_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def encoding_role(encoding: str) -> str | None:
    """``"color"``, ``"depth"`` or ``None`` (unknown) for a ``sensor_msgs/Image`` encoding."""
    enc = ENCODINGS.get(encoding)
    return enc.role if enc else None


def compressed_role(format: str, topic: str = "") -> str:
    """``"color"`` or ``"depth"`` for a ``sensor_msgs/CompressedImage`` ``format`` string.

    ``format`` is e.g. ``"rgb8; jpeg compressed bgr8"``, ``"16UC1; compressedDepth png"``,
    ``"16UC1; tiff compressed"`` (iai_kinect2) or just ``"jpeg"``/``"png"``; when it names no
    encoding, a ``topic`` with "depth" in its name is taken as depth.
    """
    f = format.lower()
    if "compresseddepth" in f:
        return "depth"
    first_role = encoding_role(format.split(";")[0].strip())
    if first_role is not None:
        return first_role
    # No encoding named: iai_kinect2 sends depth as plain TIFF; else trust the topic name.
    if "tif" in f or "depth" in topic.lower():
        return "depth"
    return "color"


def check_size(width: int, height: int, *, what: str) -> None:
    """Refuse image sizes no camera produces before anything is allocated for them."""
    if width <= 0 or height <= 0:
        raise LogReadError(f"{what} has an empty size {width}x{height}")
    if width > MAX_SIDE_PX or height > MAX_SIDE_PX or width * height > MAX_PIXELS:
        raise LogReadError(
            f"{what} claims a size of {width}x{height}, larger than any camera "
            f"(limit {MAX_SIDE_PX} px a side, {MAX_PIXELS} px); the log is corrupt"
        )


def raw_image_array(
    *,
    encoding: str,
    width: int,
    height: int,
    step: int,
    is_bigendian: bool,
    data: bytes | np.ndarray,
    what: str = "image",
) -> np.ndarray:
    """View the pixel rows of a ``sensor_msgs/Image`` as an array (no copy where possible).

    Returns
    -------
    ndarray, (H, W) or (H, W, C), native byte order, dtype from :data:`ENCODINGS`.
    """
    enc = ENCODINGS.get(encoding)
    if enc is None:
        raise LogReadError(
            f"{what} has the unsupported encoding {encoding!r} (supported: {', '.join(ENCODINGS)})"
        )
    check_size(width, height, what=what)
    itemsize = np.dtype(enc.dtype).itemsize
    row_bytes = width * enc.channels * itemsize
    if step < row_bytes:
        raise LogReadError(
            f"{what} has step {step} bytes but {width} px of {encoding} need {row_bytes}"
        )
    buf = np.frombuffer(data, dtype=np.uint8)
    # The last row need not carry its padding; ROS writers always send step * height.
    needed = step * (height - 1) + row_bytes
    if buf.size < needed:
        raise LogReadError(
            f"{what} claims {width}x{height} {encoding} (step {step}) = {step * height} bytes "
            f"but carries {buf.size}"
        )
    if buf.size < step * height:  # last row sent without its padding: pad a copy
        buf = np.concatenate([buf[:needed], np.zeros(step * height - needed, np.uint8)])
    pix = buf[: step * height].reshape(height, step)[:, :row_bytes]
    order = ">" if is_bigendian else "<"
    dt = np.dtype(enc.dtype).newbyteorder(order) if itemsize > 1 else np.dtype(enc.dtype)
    if not pix.flags.c_contiguous:
        pix = np.ascontiguousarray(pix)
    arr = pix.view(dt)
    if itemsize > 1 and not dt.isnative:
        arr = arr.astype(dt.newbyteorder("="))
    shape = (height, width) if enc.channels == 1 else (height, width, enc.channels)
    return arr.reshape(shape)


def to_color_rgb(array: np.ndarray, encoding: str) -> np.ndarray:
    """(H, W, 3) uint8 RGB from a raw colour array of ``encoding`` (mono replicated).

    Channel swaps go through ``cv2.cvtColor`` (0.3 ms for 1920x1080, against 14 ms for numpy
    fancy indexing). The result is always a fresh, writable array.
    """
    import cv2

    a = np.ascontiguousarray(array, dtype=np.uint8)
    if a.ndim == 2:
        return cv2.cvtColor(a, cv2.COLOR_GRAY2RGB)
    code = {
        "bgr8": cv2.COLOR_BGR2RGB,
        "8UC3": cv2.COLOR_BGR2RGB,
        "bgra8": cv2.COLOR_BGRA2RGB,
        "rgba8": cv2.COLOR_RGBA2RGB,
    }.get(encoding)
    if code is None:  # rgb8
        return a.copy()
    return cv2.cvtColor(a, code)


def to_depth_m(array: np.ndarray, *, scale_m: float) -> np.ndarray:
    """(H, W) float32 metres from stored depth units; 0, negative, non-finite → NaN."""
    if array.dtype.kind in "ui":
        # Divide (not multiply by 1e-3): mm / 1000 is then correctly rounded in float32.
        depth = array.astype(np.float32)
        if scale_m != 1.0:
            depth /= np.float32(round(1.0 / scale_m))
        depth[array == 0] = np.nan
        return depth
    depth = np.array(array, dtype=np.float32)
    if scale_m != 1.0:
        depth *= np.float32(scale_m)
    depth[~(depth > 0)] = np.nan  # also catches NaN
    depth[np.isinf(depth)] = np.nan
    return depth


def decode_image(
    *,
    encoding: str,
    width: int,
    height: int,
    step: int,
    is_bigendian: bool,
    data: bytes | np.ndarray,
    role: str,
    what: str = "image",
) -> np.ndarray:
    """Decode a ``sensor_msgs/Image`` into RGB uint8 (``role="color"``) or depth metres."""
    arr = raw_image_array(
        encoding=encoding,
        width=width,
        height=height,
        step=step,
        is_bigendian=is_bigendian,
        data=data,
        what=what,
    )
    enc = ENCODINGS[encoding]
    if enc.role != role:
        raise LogReadError(f"{what} has encoding {encoding!r}, which is not a {role} encoding")
    if role == "color":
        return to_color_rgb(arr, encoding)
    return to_depth_m(arr, scale_m=enc.depth_scale_m)


def encoded_image_size(data: bytes) -> tuple[int, int] | None:
    """(width, height) read from a PNG, JPEG or TIFF header without decoding; None if unknown."""
    b = bytes(data[:65536]) if not isinstance(data, bytes) else data
    if b.startswith(_PNG_SIGNATURE) and len(b) >= 24 and b[12:16] == b"IHDR":
        w, h = struct.unpack(">II", b[16:24])
        return int(w), int(h)
    if b.startswith(b"\xff\xd8"):
        return _jpeg_size(b)
    if b[:4] in (b"II*\x00", b"MM\x00*"):
        return _tiff_size(b)
    return None


def _jpeg_size(b: bytes) -> tuple[int, int] | None:
    i = 2
    n = len(b)
    while i + 4 <= n:
        if b[i] != 0xFF:
            return None
        marker = b[i + 1]
        if marker == 0xFF:  # fill byte
            i += 1
            continue
        if marker in (0xD8, 0x01) or 0xD0 <= marker <= 0xD7:
            i += 2
            continue
        (length,) = struct.unpack(">H", b[i + 2 : i + 4])
        if 0xC0 <= marker <= 0xCF and marker not in (0xC4, 0xC8, 0xCC):
            if i + 9 > n:
                return None
            h, w = struct.unpack(">HH", b[i + 5 : i + 9])
            return int(w), int(h)
        i += 2 + length
    return None


def _tiff_size(b: bytes) -> tuple[int, int] | None:
    bo = "<" if b[:2] == b"II" else ">"
    if len(b) < 8:
        return None
    (ifd,) = struct.unpack(bo + "I", b[4:8])
    if ifd + 2 > len(b):
        return None
    (count,) = struct.unpack(bo + "H", b[ifd : ifd + 2])
    size: dict[int, int] = {}
    for k in range(count):
        off = ifd + 2 + 12 * k
        if off + 12 > len(b):
            break
        tag, typ = struct.unpack(bo + "HH", b[off : off + 4])
        if tag in (256, 257):
            fmt = bo + ("H" if typ == 3 else "I")
            (val,) = struct.unpack(fmt, b[off + 8 : off + 8 + struct.calcsize(fmt)])
            size[tag] = int(val)
    if 256 in size and 257 in size:
        return size[256], size[257]
    return None


def _imdecode(
    payload: bytes, *, what: str, expect_size: tuple[int, int] | None = None
) -> np.ndarray:
    import cv2

    size = encoded_image_size(payload)
    if size is None:
        raise LogReadError(f"{what} is not a PNG, JPEG or TIFF image (cannot read its header)")
    check_size(*size, what=what)
    if expect_size is not None and tuple(size) != tuple(expect_size):
        # refused from its header, before decoding: a later frame cannot claim more memory
        # than the first one, which the budget admitted
        raise LogReadError(
            f"{what} is {size[0]}x{size[1]} but the first one was "
            f"{expect_size[0]}x{expect_size[1]}; ecgrasp needs a fixed image size per stream"
        )
    img = cv2.imdecode(np.frombuffer(payload, dtype=np.uint8), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise LogReadError(f"{what} could not be decoded (damaged PNG/JPEG/TIFF data)")
    return img


def decode_compressed(
    *,
    format: str,
    data: bytes | np.ndarray,
    role: str,
    what: str = "image",
    expect_size: tuple[int, int] | None = None,
) -> np.ndarray:
    """Decode a ``sensor_msgs/CompressedImage`` into RGB uint8 or depth metres (see module).
    ``expect_size`` (width, height): refuse another size from the header, before decoding."""
    payload = data if isinstance(data, bytes) else bytes(memoryview(data))
    fmt = format.lower()
    if "compresseddepth" in fmt:
        return _decode_compressed_depth(format, payload, what=what, expect_size=expect_size)
    img = _imdecode(payload, what=what, expect_size=expect_size)
    if role == "depth":
        if img.ndim != 2:
            raise LogReadError(
                f"{what} ({format!r}) decodes to {img.shape[2]} channels, depth needs 1"
            )
        if img.dtype == np.uint16:
            return to_depth_m(img, scale_m=1e-3)
        if img.dtype == np.float32:
            return to_depth_m(img, scale_m=1.0)
        raise LogReadError(
            f"{what} ({format!r}) decodes to {img.dtype}, depth needs uint16/float32"
        )
    if img.dtype != np.uint8:
        raise LogReadError(f"{what} ({format!r}) decodes to {img.dtype}, colour needs 8 bits")
    if img.ndim == 2:
        return to_color_rgb(img, "mono8")
    # OpenCV decodes to BGR(A); a payload encoded from RGB bytes says "compressed rgb8".
    stored_rgb = "compressed rgb8" in fmt
    if img.shape[2] == 4:
        return to_color_rgb(img, "rgba8" if stored_rgb else "bgra8")
    return to_color_rgb(img, "rgb8" if stored_rgb else "bgr8")


def _decode_compressed_depth(
    format: str, payload: bytes, *, what: str, expect_size: tuple[int, int] | None = None
) -> np.ndarray:
    """compressed_depth_image_transport: 12-byte ConfigHeader then PNG (or RVL: refused)."""
    if "rvl" in format.lower():
        raise LogReadError(f"{what} uses compressedDepth RVL ({format!r}), which is not supported")
    if payload.startswith(_PNG_SIGNATURE):  # some writers omit the header for 16UC1
        header = None
        png = payload
    else:
        if len(payload) < _COMPRESSED_DEPTH_HEADER.size:
            raise LogReadError(f"{what} compressedDepth message is shorter than its header")
        header = _COMPRESSED_DEPTH_HEADER.unpack_from(payload)
        png = payload[_COMPRESSED_DEPTH_HEADER.size :]
    img = _imdecode(png, what=what, expect_size=expect_size)
    if img.ndim != 2 or img.dtype != np.uint16:
        raise LogReadError(f"{what} compressedDepth PNG is not 16-bit single-channel")
    original = format.split(";")[0].strip()
    if original == "32FC1":
        if header is None:
            raise LogReadError(f"{what} 32FC1 compressedDepth has no quantisation header")
        _, quant_a, quant_b = header
        # Inverse-depth quantisation: depth = A / (q - B), q = 0 means no reading.
        q = img.astype(np.float32)
        with np.errstate(divide="ignore", invalid="ignore"):
            depth = np.float32(quant_a) / (q - np.float32(quant_b))
        depth[img == 0] = np.nan
        depth[~(depth > 0) | ~np.isfinite(depth)] = np.nan
        return depth.astype(np.float32, copy=False)
    return to_depth_m(img, scale_m=1e-3)
