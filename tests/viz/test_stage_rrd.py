"""Every stage command takes ``--rrd``: the recording holds that stage's entities."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from typer.testing import CliRunner
from viz_rrd import Recording

from ecgrasp.io.artifact import read_artifact
from ecgrasp.simulate import read_ground_truth
from ecgrasp.viz import entities as ent
from ecgrasp_cli.app import app

SAMPLE = Path(__file__).resolve().parents[2] / "sample_data" / "experiment3.mcap"


def _apple_id(objects_path) -> str:
    """``id:N`` of the fitted object nearest the simulated apple (the detector sees none)."""
    truth = read_ground_truth(SAMPLE).scene
    apple = next(o for o in truth.objects if o.label == "apple")
    objs = read_artifact(objects_path).frames[0].tables["objects"]
    d = np.linalg.norm(objs["center_table_m"][:, :2] - np.array(apple.center_xy_table_m), axis=1)
    return f"id:{int(objs['id'][np.argmin(d)])}"


def _run(args):
    r = CliRunner().invoke(app, args)
    assert r.exit_code in (0, 3), r.output
    return r


def test_segment_fit_field_and_place_each_write_their_recording(tmp_path):
    seg, obj, fld = tmp_path / "seg.mcap", tmp_path / "obj.mcap", tmp_path / "field.mcap"
    _run(
        ["segment", str(SAMPLE), "--frames", "0", "-o", str(seg), "--rrd", str(tmp_path / "s.rrd")]
    )
    _run(["fit-ellipses", str(seg), "-o", str(obj), "--rrd", str(tmp_path / "o.rrd")])
    target = _apple_id(obj)
    # the paper's rule moves the cup and the box: two stages with fields
    paper = ["--interference", "dt"]
    _run(
        ["field", str(obj), "-t", target, "-o", str(fld), "--rrd", str(tmp_path / "f.rrd"), *paper]
    )
    _run(
        [
            "place",
            str(obj),
            "-t",
            "id:1",
            "-o",
            str(tmp_path / "p.json"),
            "--rrd",
            str(tmp_path / "p.rrd"),
            *paper,
        ]
    )
    seg_ents = Recording(tmp_path / "s.rrd").entities
    obj_ents = Recording(tmp_path / "o.rrd").entities
    fld_ents = Recording(tmp_path / "f.rrd").entities
    plan_ents = Recording(tmp_path / "p.rrd").entities
    assert ent.OBJECT_POINTS in seg_ents and ent.SEGMENTATION in seg_ents
    assert ent.OBJECT_ELLIPSES in obj_ents and ent.OBJECT_ELLIPSES not in seg_ents
    assert ent.field_2d(1, "resultant") in fld_ents, sorted(fld_ents)
    assert {ent.PLAN_MOVES, ent.PLAN_SUMMARY} <= plan_ents, sorted(plan_ents)
    plan = json.loads((tmp_path / "p.json").read_text())
    assert plan["schema"] == "ecgrasp.plan/1"


def test_an_existing_rrd_is_refused_before_any_work(tmp_path):
    rrd = tmp_path / "x.rrd"
    rrd.write_bytes(b"old")
    out = tmp_path / "seg.mcap"
    r = CliRunner().invoke(
        app, ["segment", str(SAMPLE), "--frames", "0", "-o", str(out), "--rrd", str(rrd)]
    )
    assert r.exit_code == 1
    assert "already exists" in str(r.exception) or "already exists" in r.output
    assert not out.exists() and rrd.read_bytes() == b"old"
