"""Geometry under bad data, through ``run_pipeline`` and ``ecgrasp place``: a clear status or a
one-line error, never an exception or a traceback.

Frames: 200 small boxes on a table, an object taller than the camera's height above the table,
a camera looking at a wall, all-NaN depth, a bare table. The depth images are ray-cast here
(box tops only over a tilted table plane) or rendered by the simulator (the tall object).
"""

from __future__ import annotations

import dataclasses
import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ecgrasp.config import load_config
from ecgrasp.errors import EcgraspError, LogReadError
from ecgrasp.place.plan import validate_plan
from ecgrasp.segment.params import SegmentParams
from ecgrasp.stages.pipeline import run_pipeline

ECGRASP = str(Path(sys.executable).parent / "ecgrasp")
# the helpers of this folder's conftest.py, by path: "import conftest" could be another folder's
_spec = importlib.util.spec_from_file_location(
    "pipeline_conftest_helpers", Path(__file__).with_name("conftest.py")
)
_helpers = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_helpers)
K_SD, plane_depth, write_depth_log = _helpers.K_SD, _helpers.plane_depth, _helpers.write_depth_log
CAM_HEIGHT_M = 0.8
TILT_DEG = 50.0


def boxes_depth(centers_m, *, side_m: float, height_m: float) -> np.ndarray:
    """Depth (424, 512) of square box tops over the table of :func:`plane_depth`.

    ``centers_m`` are (a, b) in the table plane: a along the camera's x axis, b away from the
    camera (n x x, n the table normal). Box sides are not drawn: the tops are enough for the
    segmenter to find one cluster per box.
    """
    K = K_SD
    u, v = np.meshgrid(np.arange(K.width), np.arange(K.height))
    ray = np.stack([(u - K.cx) / K.fx, (v - K.cy) / K.fy, np.ones(u.shape)], -1)
    t = np.deg2rad(TILT_DEG)
    n = np.array([0.0, -np.cos(t), -np.sin(t)])
    e1 = np.array([1.0, 0.0, 0.0])
    e2 = np.cross(n, e1)
    den = ray @ n
    with np.errstate(divide="ignore", invalid="ignore"):
        z_table = -CAM_HEIGHT_M / den
        z_top = -(CAM_HEIGHT_M - height_m) / den
    p = ray * z_top[..., None]
    a, b = p @ e1, p @ e2
    top = np.zeros(u.shape, bool)
    for ca, cb in centers_m:
        top |= (np.abs(a - ca) < side_m / 2) & (np.abs(b - cb) < side_m / 2)
    z = np.where(top & (z_top > 0), z_top, z_table)
    z[~(z > 0) | (z > 4.0)] = np.nan
    return z.astype(np.float32)


@pytest.fixture(scope="module")
def many_log(tmp_path_factory) -> Path:
    """200 boxes (2.5 cm square, 3 cm high) on a 20 x 10 grid, 4 cm apart."""
    grid = [(x, y) for x in np.linspace(-0.38, 0.38, 20) for y in np.linspace(0.5, 0.86, 10)]
    d = boxes_depth(grid, side_m=0.025, height_m=0.03)
    return write_depth_log(tmp_path_factory.mktemp("many") / "many.mcap", [d])


@pytest.fixture(scope="module")
def tall_log(tmp_path_factory):
    """The experiment-3 scene with its beverage 0.3 m taller than the camera is high."""
    from ecgrasp.simulate import named_layout
    from ecgrasp.simulate.recorder import record_scene

    scene = named_layout("experiment3")
    cam_h = float((np.linalg.inv(scene.T_base_from_table) @ scene.T_base_from_camera)[2, 3])
    objs = list(scene.objects)
    k = next(i for i, o in enumerate(objs) if o.label == "beverage")
    o = objs[k]
    objs[k] = dataclasses.replace(o, size_m=(o.size_m[0], o.size_m[1], cam_h + 0.3))
    p = tmp_path_factory.mktemp("tall") / "tall.mcap"
    record_scene(scene.with_objects(objs), p, frames=1, seed=0)
    return p, objs[k], cam_h


def _wall() -> np.ndarray:
    """A wall 0.6-0.86 m in front of the camera, slanted, with 3 mm noise."""
    g = np.random.default_rng(0)
    u, _ = np.meshgrid(np.arange(K_SD.width), np.arange(K_SD.height))
    return (0.6 + 0.0005 * u + g.normal(0.0, 0.003, u.shape)).astype(np.float32)


def _place(log: Path, out: Path, *extra: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [ECGRASP, "place", str(log), "--no-detect", "-o", str(out), *extra],
        capture_output=True,
        text=True,
    )


def _one_error_line(r: subprocess.CompletedProcess) -> str:
    assert "Traceback" not in r.stderr
    lines = [x for x in r.stderr.splitlines() if x.strip()]
    assert len(lines) == 1, r.stderr
    assert lines[0].startswith("error: ") and "unexpected" not in lines[0]
    return lines[0]


def test_200_objects_are_all_found_and_planned(tmp_path, many_log):
    cfg = load_config().with_overrides("place", dt_m=0.05, interference="dt")
    res = run_pipeline(many_log, config=cfg, detect=False, target="id:1")
    plan = res.plan
    validate_plan(plan)
    assert plan["status"] == "ok"
    objects = res.artifacts["fit-ellipses"].frames[0].tables["objects"]
    assert len(objects["id"]) >= 190  # a few far-row boxes are under the cluster size limits
    sizes = np.asarray(objects["size_m"])
    assert np.allclose(np.median(sizes, axis=0), [0.025, 0.025, 0.03], atol=0.005)
    assert "field" not in res.artifacts  # not built unless asked for (it took minutes here)
    # the CLI: the same plan, exit 0, a summary and no traceback
    out = tmp_path / "p.json"
    r = _place(many_log, out, "-t", "id:1", "--dt", "0.05", "--interference", "dt")
    assert r.returncode == 0, r.stderr
    assert "Traceback" not in r.stderr
    cli_plan = json.loads(out.read_text())
    assert [m["object_id"] for m in cli_plan["moves"]] == [m["object_id"] for m in plan["moves"]]


def test_an_object_taller_than_the_camera_height_is_clipped_not_fatal(tmp_path, tall_log):
    log, tall, cam_h = tall_log
    res = run_pipeline(log, config=load_config(), detect=False)
    plan = res.plan
    validate_plan(plan)
    assert plan["status"] in ("ok", "no_interference", "infeasible")
    xy = np.array([o["center_table_m"][:2] for o in plan["objects"]])
    d = np.linalg.norm(xy - np.asarray(tall.center_xy_table_m), axis=1)
    k = int(np.argmin(d))
    assert d[k] < 0.03  # found where it stands ...
    h = plan["objects"][k]["size_m"][2]
    # ... but only its part below the pass-through ceiling is seen: its height is clipped
    assert 0.2 < h <= SegmentParams().height_max_m + 1e-6 < cam_h + 0.3
    r = _place(log, tmp_path / "p.json")
    assert r.returncode in (0, 3), r.stderr
    assert "Traceback" not in r.stderr
    assert json.loads((tmp_path / "p.json").read_text())["status"] == plan["status"]


@pytest.mark.parametrize("case", ["wall", "table"])
def test_no_objects_gives_target_not_found(tmp_path, case):
    depth = _wall() if case == "wall" else plane_depth(height_m=CAM_HEIGHT_M, tilt_deg=TILT_DEG)
    log = write_depth_log(tmp_path / f"{case}.mcap", [depth, depth])
    for kw in ({}, {"frame": 1}):
        plan = run_pipeline(log, config=load_config(), detect=False, target="id:1", **kw).plan
        validate_plan(plan)
        assert plan["status"] == "target_not_found"
        assert plan["reason"] == "no object has id 1 (ids: none)"
        assert plan["moves"] == [] and plan["objects"] == []
    out = tmp_path / "p.json"
    r = _place(log, out, "-t", "id:1")
    assert r.returncode == 3 and "Traceback" not in r.stderr, r.stderr
    assert json.loads(out.read_text())["status"] == "target_not_found"


def test_all_nan_depth_is_one_line_error_with_and_without_frame(tmp_path):
    nan = np.full((K_SD.height, K_SD.width), np.nan, np.float32)
    log = write_depth_log(tmp_path / "nan.mcap", [nan, nan])
    with pytest.raises(LogReadError, match=r"has depth readings on 20% of its pixels") as e1:
        run_pipeline(log, config=load_config(), detect=False, target="id:1")
    # an explicit --frame skips the validity check: segmentation then fails, as a value
    with pytest.raises(EcgraspError, match=r"only 0 pixels have a depth reading") as e2:
        run_pipeline(log, config=load_config(), detect=False, target="id:1", frame=0)
    for e in (e1, e2):
        assert "\n" not in str(e.value)
    for extra, message in (
        ((), "has depth readings on 20% of its pixels"),
        (("--frame", "0"), "perception failed on frame 0"),
    ):
        out = tmp_path / "p.json"
        r = _place(log, out, "-t", "id:1", *extra)
        assert r.returncode == 1
        assert message in _one_error_line(r)
        assert not out.exists()
