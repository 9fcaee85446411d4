"""Static TF chaining, T_base_from_camera files, user intrinsics."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ecgrasp.errors import ConfigError
from ecgrasp.io.extrinsics import chain_static_tf, check_rigid, load_extrinsics, parse_intrinsics
from ecgrasp.transforms import make_transform, rotation_z


def _T(yaw, t):
    return make_transform(rotation_z(yaw), np.asarray(t, float))


def test_chain_stops_at_base_link_below_world():
    T_wb, T_bm, T_mc = _T(1.0, [9, 9, 0]), _T(0.2, [0.1, 0, 1]), _T(-0.4, [0, 0.3, 0])
    edges = [("world", "base_link", T_wb), ("base_link", "mount", T_bm), ("/mount", "cam", T_mc)]
    base, T = chain_static_tf(edges, "cam")
    assert base == "base_link"
    np.testing.assert_allclose(T, T_bm @ T_mc)
    p_cam = np.array([0.2, -0.1, 1.5, 1.0])
    np.testing.assert_allclose(T @ p_cam, T_bm @ (T_mc @ p_cam))
    base, T = chain_static_tf(edges, "cam", base_frame="world")
    assert base == "world"
    np.testing.assert_allclose(T, T_wb @ T_bm @ T_mc)


def test_chain_to_root_without_base_names_and_missing_camera():
    edges = [("rig", "cam", _T(0.5, [1, 2, 3]))]
    base, T = chain_static_tf(edges, "cam")
    assert base == "rig"
    np.testing.assert_allclose(T[:3, 3], [1, 2, 3])
    assert chain_static_tf(edges, "other_cam") is None
    assert chain_static_tf(edges, "cam", base_frame="base_link") is None
    assert chain_static_tf([], "") is None


def test_chain_survives_a_cycle():
    edges = [("a", "b", np.eye(4)), ("b", "a", np.eye(4)), ("b", "cam", np.eye(4))]
    base, _ = chain_static_tf(edges, "cam")
    assert base in ("a", "b")


def test_extrinsics_files_yaml_json_flat(tmp_path):
    T = _T(0.7, [0.4, -0.3, 1.2])
    (tmp_path / "a.yaml").write_text(
        "T_base_from_camera:\n" + "".join(f"  - {row}\n" for row in T.tolist())
    )
    (tmp_path / "b.json").write_text(json.dumps(T.tolist()))
    (tmp_path / "c.json").write_text(json.dumps({"T_base_from_camera": T.ravel().tolist()}))
    for name in ("a.yaml", "b.json", "c.json"):
        np.testing.assert_allclose(load_extrinsics(tmp_path / name), T)


@pytest.mark.parametrize(
    ("content", "fragment"),
    [
        ("[[1, 0, 0], [0, 1, 0], [0, 0, 1]]", "must be a 4x4 matrix, got shape (3, 3)"),
        ('{"T": 1}', "has no key 'T_base_from_camera'"),
        ("[[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,1,1]]", "must have a last row 0 0 0 1"),
        ("[[-1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]", "is not rigid"),
        ("{not json", "is not valid JSON"),
    ],
)
def test_bad_extrinsics_files(tmp_path, content, fragment):
    f = tmp_path / "T.json"
    f.write_text(content)
    with pytest.raises(ConfigError, match=fragment.replace("(", r"\(").replace(")", r"\)")):
        load_extrinsics(f)


def test_missing_extrinsics_file(tmp_path):
    with pytest.raises(ConfigError, match="does not exist"):
        load_extrinsics(tmp_path / "nope.yaml")


def test_rigid_tolerates_printed_digits():
    R = np.round(rotation_z(0.3), 6)
    check_rigid(make_transform(R, [0, 0, 0]), what="T")


def test_parse_intrinsics_string_and_files(tmp_path):
    K = parse_intrinsics("612.9, 613.1, 322.5, 248.1")
    assert (K.fx, K.fy, K.cx, K.cy, K.width, K.height) == (612.9, 613.1, 322.5, 248.1, 0, 0)
    K = parse_intrinsics("500,500,320,240,640,480")
    assert (K.width, K.height) == (640, 480)
    (tmp_path / "k.yaml").write_text(
        "image_width: 640\nimage_height: 480\ncamera_matrix:\n  rows: 3\n  cols: 3\n"
        "  data: [525.0, 0, 319.5, 0, 526.0, 239.5, 0, 0, 1]\n"
    )
    K = parse_intrinsics(str(tmp_path / "k.yaml"))
    assert (K.fx, K.fy, K.cx, K.cy, K.width) == (525.0, 526.0, 319.5, 239.5, 640)
    with pytest.raises(ConfigError, match="expected fx,fy,cx,cy"):
        parse_intrinsics("1,2,3")
    with pytest.raises(ConfigError, match="must be positive"):
        parse_intrinsics("0,1,2,3")
