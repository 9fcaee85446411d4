"""The table-driven image codec: raw encodings, step/byte order, compressed formats, size guards."""

from __future__ import annotations

import struct
import tracemalloc

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ecgrasp.errors import LogReadError
from ecgrasp.io import image_codec as ic


def _raw(arr: np.ndarray, *, pad: int = 0, big: bool = False) -> tuple[bytes, int]:
    a = np.ascontiguousarray(arr)
    if big:
        a = a.astype(a.dtype.newbyteorder(">"))
    rows = a.reshape(a.shape[0], -1).view(np.uint8)
    if pad:
        rows = np.hstack([rows, np.zeros((a.shape[0], pad), np.uint8)])
    return rows.tobytes(), rows.shape[1]


def test_table_covers_the_issue_encodings():
    assert {"rgb8", "bgr8", "rgba8", "bgra8", "mono8"} <= {
        k for k, v in ic.ENCODINGS.items() if v.role == "color"
    }
    assert {"16UC1", "mono16", "32FC1"} == {k for k, v in ic.ENCODINGS.items() if v.role == "depth"}
    assert ic.ENCODINGS["16UC1"].depth_scale_m == 1e-3 and ic.ENCODINGS["32FC1"].depth_scale_m == 1


@pytest.mark.parametrize("big", [False, True])
def test_16uc1_padded_rows_and_byte_order(big):
    g = np.random.default_rng(0)
    mm = g.integers(0, 65535, size=(5, 7)).astype(np.uint16)
    mm[0, 0] = 0
    data, step = _raw(mm, pad=3, big=big)
    d = ic.decode_image(
        encoding="16UC1", width=7, height=5, step=step, is_bigendian=big, data=data, role="depth"
    )
    assert d.dtype == np.float32 and d.shape == (5, 7)
    assert np.isnan(d[0, 0])
    np.testing.assert_array_equal(d[mm > 0], mm[mm > 0].astype(np.float32) / np.float32(1000))


def test_32fc1_non_positive_and_non_finite_become_nan():
    z = np.array([[0.5, 0.0, -1.0], [np.inf, np.nan, 2.25]], np.float32)
    data, step = _raw(z, big=True)
    d = ic.decode_image(
        encoding="32FC1", width=3, height=2, step=step, is_bigendian=True, data=data, role="depth"
    )
    np.testing.assert_array_equal(d, [[0.5, np.nan, np.nan], [np.nan, np.nan, 2.25]])


def test_last_row_without_padding_is_accepted():
    rgb = np.arange(2 * 3 * 3, dtype=np.uint8).reshape(2, 3, 3)
    data, step = _raw(rgb, pad=4)
    out = ic.decode_image(
        encoding="rgb8", width=3, height=2, step=step, is_bigendian=False, data=data[:-4],
        role="color",
    )  # fmt: skip
    np.testing.assert_array_equal(out, rgb)


def test_bgra8_drops_alpha_and_swaps_to_rgb():
    bgra = np.array([[[1, 2, 3, 4], [5, 6, 7, 8]]], np.uint8)
    data, step = _raw(bgra)
    out = ic.decode_image(
        encoding="bgra8", width=2, height=1, step=step, is_bigendian=False, data=data, role="color"
    )
    np.testing.assert_array_equal(out, [[[3, 2, 1], [7, 6, 5]]])
    assert out.flags.c_contiguous


def test_role_mismatch_and_unknown_encoding_are_refused():
    with pytest.raises(LogReadError, match="'rgb8', which is not a depth encoding"):
        ic.decode_image(
            encoding="rgb8", width=1, height=1, step=3, is_bigendian=False, data=b"abc",
            role="depth",
        )  # fmt: skip
    with pytest.raises(LogReadError, match="unsupported encoding 'bayer_rggb8'"):
        ic.raw_image_array(
            encoding="bayer_rggb8", width=1, height=1, step=1, is_bigendian=False, data=b"a"
        )


def test_step_smaller_than_a_row_is_refused():
    with pytest.raises(LogReadError, match="step 5 bytes but 2 px of rgb8 need 6"):
        ic.raw_image_array(encoding="rgb8", width=2, height=1, step=5, is_bigendian=False, data=b"")


def test_huge_header_is_refused_without_allocating():
    tracemalloc.start()
    with pytest.raises(LogReadError, match="claims a size of 100000x100000"):
        ic.raw_image_array(
            encoding="16UC1", width=100000, height=100000, step=200000, is_bigendian=False,
            data=b"\x00" * 16,
        )  # fmt: skip
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert peak < 1_000_000


def test_png_jpeg_tiff_sizes_from_headers():
    img = np.zeros((17, 23), np.uint16)
    for ext in (".png", ".tiff"):
        ok, buf = cv2.imencode(ext, img)
        assert ok and ic.encoded_image_size(buf.tobytes()) == (23, 17)
    ok, buf = cv2.imencode(".jpg", np.zeros((17, 23, 3), np.uint8))
    assert ok and ic.encoded_image_size(buf.tobytes()) == (23, 17)
    assert ic.encoded_image_size(b"GIF89a....") is None


def test_compressed_png_claiming_a_huge_size_is_refused():
    _ok, buf = cv2.imencode(".png", np.zeros((4, 4, 3), np.uint8))
    b = bytearray(buf.tobytes())
    b[16:24] = struct.pack(">II", 100000, 100000)
    with pytest.raises(LogReadError, match="claims a size of 100000x100000"):
        ic.decode_compressed(format="png", data=bytes(b), role="color")


def test_compressed_depth_32fc1_inverse_depth_quantisation():
    """image_transport's 32FC1 compressedDepth: q = A / z + B, decoded z = A / (q - B)."""
    depth_max, quant = 10.0, 100.0
    A = quant * (quant + 1.0)
    B = 1.0 - A / depth_max
    z = np.array([[0.5, 1.0, 2.0], [3.0, 0.0, 7.5]], np.float32)
    q = np.where(z > 0, A / np.where(z > 0, z, 1) + B, 0).round().astype(np.uint16)
    ok, png = cv2.imencode(".png", q)
    assert ok
    payload = struct.pack("<iff", 0, A, B) + png.tobytes()
    d = ic.decode_compressed(format="32FC1; compressedDepth png", data=payload, role="depth")
    assert np.isnan(d[1, 1])
    ok_mask = z > 0
    # Quantisation error of inverse depth: dz ~ z^2 / A per step.
    np.testing.assert_allclose(d[ok_mask], z[ok_mask], atol=float((z.max() ** 2) / A))


def test_compressed_depth_16uc1_with_header_and_rvl_refused():
    mm = np.array([[0, 1000, 65535]], np.uint16)
    _ok, png = cv2.imencode(".png", mm)
    d = ic.decode_compressed(
        format="16UC1; compressedDepth png", data=bytes(12) + png.tobytes(), role="depth"
    )
    np.testing.assert_array_equal(d, [[np.nan, 1.0, np.float32(65535) / np.float32(1000)]])
    with pytest.raises(LogReadError, match="RVL"):
        ic.decode_compressed(format="16UC1; compressedDepth rvl", data=b"xx", role="depth")


def test_damaged_compressed_data():
    with pytest.raises(LogReadError, match="not a PNG, JPEG or TIFF"):
        ic.decode_compressed(format="jpeg", data=b"\x00" * 50, role="color")
    _ok, buf = cv2.imencode(".png", np.zeros((4, 4, 3), np.uint8))
    with pytest.raises(LogReadError, match="could not be decoded"):
        ic.decode_compressed(format="png", data=buf.tobytes()[:40], role="color")


def test_compressed_roles_from_format_strings():
    assert ic.compressed_role("rgb8; jpeg compressed bgr8") == "color"
    assert ic.compressed_role("jpeg") == "color"
    assert ic.compressed_role("16UC1; compressedDepth png") == "depth"
    assert ic.compressed_role("16UC1; tiff compressed") == "depth"
    assert ic.compressed_role("32FC1; compressedDepth") == "depth"
    assert ic.compressed_role("png", "/camera/depth/image_raw/compressed") == "depth"
    assert ic.compressed_role("rgb8; tiff compressed bgr8") == "color"
    assert ic.compressed_role("tiff") == "depth"
    assert ic.compressed_role("rgb8; png compressed bgr8", "/depth_cam/rgb/compressed") == "color"


@settings(max_examples=60, deadline=None)
@given(
    encoding=st.sampled_from(sorted(ic.ENCODINGS)),
    width=st.integers(1, 9),
    height=st.integers(1, 7),
    pad=st.integers(0, 5),
    big=st.booleans(),
    seed=st.integers(0, 2**16),
)
def test_raw_round_trip_any_layout(encoding, width, height, pad, big, seed):
    """Whatever the size, padding and byte order, the view equals the array written."""
    enc = ic.ENCODINGS[encoding]
    g = np.random.default_rng(seed)
    shape = (height, width) if enc.channels == 1 else (height, width, enc.channels)
    if enc.dtype == "f4":
        arr = g.uniform(0.1, 5.0, size=shape).astype(np.float32)
    else:
        arr = g.integers(0, np.iinfo(enc.dtype).max, size=shape, endpoint=True).astype(enc.dtype)
    data, step = _raw(arr, pad=pad, big=big)
    out = ic.raw_image_array(
        encoding=encoding, width=width, height=height, step=step, is_bigendian=big, data=data
    )
    assert out.dtype.isnative and out.shape == shape
    np.testing.assert_array_equal(out, arr)
