"""Configuration: defaults from the stage records, TOML overlay, command-line overrides, errors."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from ecgrasp.config import build_records, load_config, settings
from ecgrasp.errors import ConfigError
from ecgrasp.place.planner import PlannerParams
from ecgrasp.segment.params import SegmentParams


def test_defaults_are_the_stage_records_defaults():
    cfg = load_config()
    recs = build_records(cfg)
    assert recs["segment"] == SegmentParams()
    assert recs["place"] == PlannerParams()
    assert cfg.get("place", "dt_m") == 0.15
    assert cfg.source("place", "dt_m") == "default"
    keys = {(s.section, s.key) for s in settings()}
    assert {("field", "mu"), ("place", "clearance_m"), ("reader", "depth_topic")} <= keys


def test_file_overrides_defaults_and_command_line_overrides_file(tmp_path):
    p = tmp_path / "ecgrasp.toml"
    p.write_text(
        "[place]\ndt_m = 0.2\nclearance_m = 0.02\n[field]\nmu = 3\n"
        "[segment]\nworkspace_m = [-0.5, -0.8, 0.5, -0.2]\n[pipeline]\ntarget = 'apple'\n"
    )
    cfg = load_config(p)
    assert cfg.get("place", "dt_m") == 0.2
    assert cfg.source("place", "dt_m") == f"file {p}"
    assert cfg.get("field", "mu") == 3.0 and isinstance(cfg.get("field", "mu"), float)
    assert cfg.get("segment", "workspace_m") == (-0.5, -0.8, 0.5, -0.2)
    cli = cfg.with_overrides("place", dt_m=0.1, clearance_m=None)
    assert cli.get("place", "dt_m") == 0.1 and cli.source("place", "dt_m") == "command line"
    assert cli.get("place", "clearance_m") == 0.02
    recs = build_records(cli)
    assert recs["place"].dt_m == 0.1 and recs["place"].field.mu == 3.0
    assert recs["segment"].workspace_m == (-0.5, -0.8, 0.5, -0.2)
    d = cli.to_dict()
    assert d["place"]["dt_m"] == {"value": 0.1, "source": "command line"}


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[plaec]\ndt_m = 1\n", "unknown section [plaec]; sections are reader, detect"),
        ("[place]\ndt = 1\n", "unknown setting place.dt; [place] has method, interference, dt_m"),
        ("[place]\ndt_m = 'far'\n", "place.dt_m must be a number, got 'far'"),
        ("[segment]\nmin_cluster_points = 2.5\n", "segment.min_cluster_points must be an integer"),
        ("[segment]\nworkspace_m = [1, 2]\n", "segment.workspace_m must have 4 values, got 2"),
        ("[place\n", "is not valid TOML"),
    ],
)
def test_bad_files_name_the_problem(tmp_path, text, message):
    p = tmp_path / "bad.toml"
    p.write_text(text)
    with pytest.raises(ConfigError, match=message.replace("[", r"\[").replace("]", r"\]")):
        load_config(p)


def test_values_the_records_reject_are_config_errors(tmp_path):
    p = tmp_path / "c.toml"
    p.write_text("[place]\ndt_m = -1.0\n")
    with pytest.raises(ConfigError, match="invalid configuration: dt_m must be"):
        build_records(load_config(p))


def test_missing_file(tmp_path):
    with pytest.raises(ConfigError, match="does not exist"):
        load_config(tmp_path / "nope.toml")


def test_config_command_prints_values_and_sources(tmp_path):
    import json

    from typer.testing import CliRunner

    from ecgrasp_cli.app import app

    p = tmp_path / "c.toml"
    p.write_text("[place]\nclearance_m = 0.02\n")
    r = CliRunner().invoke(app, ["config", "--config", str(p), "--json"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    from ecgrasp.config_meaning import MEANING

    dt = MEANING[("place", "dt_m")]
    assert d["settings"]["place"]["clearance_m"] == {
        "value": 0.02,
        "source": f"file {p}",
        "meaning": MEANING[("place", "clearance_m")],
    }
    assert d["settings"]["place"]["dt_m"] == {"value": 0.15, "source": "default", "meaning": dt}
    r = CliRunner().invoke(app, ["config"])
    assert f"  dt_m = 0.15    # default: {dt}" in r.stdout


def test_every_setting_has_one_line_of_meaning_and_none_is_left_over():
    from ecgrasp.config import settings
    from ecgrasp.config_meaning import MEANING

    keys = [(s.section, s.key) for s in settings() if not s.section.startswith("segment.")]
    assert sorted(MEANING) == sorted(keys)
    for key, text in MEANING.items():
        assert text and "\n" not in text and len(text) <= 160, key


def test_every_pass_threshold_is_a_setting_with_one_line_of_meaning():
    import dataclasses
    import importlib

    from ecgrasp.config_meaning import meaning_of
    from ecgrasp.segment.pass_knobs import PASS_MODULES

    assert not any(s.section.startswith("segment.") for s in settings())  # (read when asked)
    own = [(s.section, s.key) for s in settings(passes=True) if s.section.startswith("segment.")]
    assert len(own) >= 100 and len(own) == len(set(own))
    for section, key in own:
        text = meaning_of(section, key)
        assert text and "\n" not in text and len(text) <= 100, (section, key)
    # every defaulted field of every pass's Params, and its meanings name no other
    for module in PASS_MODULES:
        params = importlib.import_module(f"ecgrasp.segment.passes.{module}").Params
        mine = [f.name for f in dataclasses.fields(params) if f.default is not dataclasses.MISSING]
        assert [k for s, k in own if s == f"segment.{params.name}"] == mine
        assert sorted(getattr(params, "meanings", {})) == sorted(mine), module


# --config -, process substitutions, text read once ------------------------------------------

ECGRASP = str(Path(sys.executable).parent / "ecgrasp")


def test_text_from_stdin_is_sourced_stdin():
    cfg = load_config(text=b"[place]\ndt_m = 0.2\n", name="-")
    assert cfg.get("place", "dt_m") == 0.2
    assert cfg.source("place", "dt_m") == "stdin"
    assert cfg.source("place", "clearance_m") == "default"
    assert cfg.file == "-"


def test_text_read_once_from_a_file_equals_the_file(tmp_path):
    p = tmp_path / "lab.toml"
    p.write_text("[place]\ndt_m = 0.2\n[pipeline]\nfuse = 2\n")
    from_file = load_config(p)
    from_text = load_config(text=p.read_text(), name=str(p))
    assert from_text.values == from_file.values and from_text.file == from_file.file == str(p)


def test_a_path_and_a_text_together_are_refused(tmp_path):
    with pytest.raises(ValueError, match="a path or a text, not both"):
        load_config(tmp_path / "c.toml", text="")


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (b"[place\n", "the configuration on stdin is not valid TOML: "),
        (b"\xff\xfe[place]\n", "the configuration on stdin is not valid TOML: 'utf-8' codec"),
        (b"[plaec]\n", "stdin: unknown section [plaec]; sections are reader"),
        (b"[place]\ndt = 1\n", "stdin: unknown setting place.dt; [place] has method"),
        (b"[place]\ndt_m = 'far'\n", "stdin: place.dt_m must be a number, got 'far'"),
    ],
)
def test_bad_text_on_stdin_names_stdin(text, message):
    with pytest.raises(ConfigError) as err:
        load_config(text=text, name="-")
    assert str(err.value).startswith(message)


def test_a_directory_is_not_a_configuration_file(tmp_path):
    with pytest.raises(ConfigError, match=f"configuration file {tmp_path} is a directory"):
        load_config(tmp_path)


def test_config_command_reads_stdin():
    from typer.testing import CliRunner

    from ecgrasp_cli.app import app

    r = CliRunner().invoke(
        app, ["config", "--config", "-", "--json"], input="[place]\ndt_m = 0.2\n"
    )
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    assert d["file"] == "-"
    dt = d["settings"]["place"]["dt_m"]
    assert (dt["value"], dt["source"]) == (0.2, "stdin")
    r = CliRunner().invoke(app, ["config", "--config", "-"], input="[field]\nmu = 2.0\n")
    assert "  mu = 2.0    # stdin: " in r.stdout


def test_config_command_reads_a_process_substitution():
    cmd = f"{ECGRASP} config --json --config <(printf '[place]\\ndt_m = 0.2\\n')"
    r = subprocess.run(["bash", "-c", cmd], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    src = d["settings"]["place"]["dt_m"]["source"]
    assert d["settings"]["place"]["dt_m"]["value"] == 0.2
    assert src.startswith("file /dev/fd/") or src.startswith("file /proc/self/fd/"), src
    assert src == f"file {d['file']}"


def test_bad_toml_on_stdin_is_one_line():
    r = subprocess.run(
        [ECGRASP, "config", "--config", "-"], input="[place\n", capture_output=True, text=True
    )
    assert r.returncode == 1 and r.stdout == ""
    lines = r.stderr.splitlines()
    assert len(lines) == 1
    assert lines[0].startswith("error: the configuration on stdin is not valid TOML: ")


def test_no_stdin_at_all_is_one_line():
    r = subprocess.run(
        ["bash", "-c", f"{ECGRASP} config --config - <&-"], capture_output=True, text=True
    )
    assert r.returncode == 1
    assert r.stderr == (
        "error: --config -: there is no standard input to read the configuration from\n"
    )


def test_the_gripper_section_reaches_the_planner_and_the_old_key_still_reads():
    text = b'[gripper]\nmax_opening_m = 0.11\nfinger_width_m = 0.03\n[place]\ninterference = "dt"\n'
    cfg = load_config(text=text)
    place = build_records(cfg)["place"]
    assert place.interference == "dt"
    assert place.gripper.max_opening_m == 0.11 and place.gripper.finger_width_m == 0.03
    assert place.to_dict()["gripper_max_width_m"] == 0.11  # the plan's key, kept
    # [place] gripper_max_width_m (before [gripper]) is read as gripper.max_opening_m
    old = load_config(text=b"[place]\ngripper_max_width_m = 0.1\n", name="old.toml")
    assert old.get("gripper", "max_opening_m") == 0.1
    assert old.source("gripper", "max_opening_m") == "file old.toml"
    both = load_config(
        text=b"[place]\ngripper_max_width_m = 0.1\n[gripper]\nmax_opening_m = 0.09\n"
    )
    assert both.get("gripper", "max_opening_m") == 0.09  # the new name wins
    with pytest.raises(ConfigError, match="interference must be 'gripper' or 'dt'"):
        build_records(load_config(text=b'[place]\ninterference = "push"\n'))
    with pytest.raises(ConfigError, match=r"gripper\.yaw_step_deg"):
        build_records(load_config(text=b"[gripper]\nyaw_step_deg = 45\n"))


# [segment.<pass>] tables ---------------------------------------------------------------------


def test_a_pass_table_sets_the_same_value_as_its_flat_key():
    from ecgrasp.config import PASS_TABLES

    nested = load_config(text="[segment.touching]\nmin_part_area_m2 = 0.002\n", name="n.toml")
    flat = load_config(text="[segment]\nsplit_touching_area_m2 = 0.002\n", name="n.toml")
    assert nested.segment() == flat.segment()
    assert nested.segment().split_touching_area_m2 == 0.002
    assert nested.source("segment", "split_touching_area_m2") == "file n.toml"
    # with flat keys beside it, in either order
    both = load_config(
        text="[segment]\nheight_min_m = 0.006\n[segment.board]\nreject = false\n", name="b"
    )
    assert both.segment().height_min_m == 0.006 and both.segment().board_reject is False
    # every table key names a real [segment] setting, each setting at most once
    keys = {s.key for s in settings() if s.section == "segment"}
    flats = [flat for table in PASS_TABLES.values() for flat in table.values()]
    assert set(flats) <= keys and len(flats) == len(set(flats))


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[segment.nope]\na = 1\n", r"unknown table \[segment\.nope\]; the passes' tables are"),
        ("[segment.touching]\nfoo = 1\n", r"unknown setting segment\.touching\.foo;"),
        (
            "[segment.touching]\nfoo = 1\n",
            r"\[segment\.touching\] has min_part_area_m2, baseline_m, crease_m",
        ),
        (
            "[segment.touching]\ncrease_m = 'deep'\n",
            r"segment\.touching\.crease_m must be a number",
        ),
        ("[segment.reject_rim]\nrim_m = true\n", r"segment\.reject_rim\.rim_m must be a number"),
        (
            "[segment]\nsplit_touching_area_m2 = 0.003\n[segment.touching]\nmin_part_area_m2 = 1\n",
            r"segment\.touching\.min_part_area_m2 and segment\.split_touching_area_m2 are one",
        ),
        ("[segment.touching]\nmin_part_area_m2 = 'big'\n", r"segment\.split_touching_area_m2"),
    ],
)
def test_bad_pass_tables_name_the_problem(text, message):
    with pytest.raises(ConfigError, match=message):
        load_config(text=text, name="c.toml")


def test_the_config_command_shows_a_pass_tables_spelling():
    from typer.testing import CliRunner

    from ecgrasp_cli.app import app

    r = CliRunner().invoke(app, ["config"])
    assert r.exit_code == 0
    line = next(ln for ln in r.stdout.splitlines() if "split_touching_area_m2 =" in ln)
    assert line.endswith("(or [segment.touching] min_part_area_m2)")


def test_a_pass_threshold_reaches_its_pass_and_changes_the_segmentation():
    from ecgrasp.segment.pass_order import reject_passes, rewrite_passes
    from ecgrasp.segment.segmenter import segment_frame
    from tests.segment.synth_scene import KINECT_SD, Thing, camera_pose, render_depth

    cfg = load_config(
        text="[segment.touching]\ncrease_m = 0.004\n[segment.reject_short]\nmin_share = 0.99\n",
        name="k.toml",
    )
    p = cfg.segment()
    assert sorted(p.tuning) == [
        ("reject_short", "min_share", 0.99),
        ("touching", "crease_m", 0.004),
    ]
    assert cfg.source("segment.touching", "crease_m") == "file k.toml"
    assert dict(cfg.listing())[("segment.touching", "rim_top_m")] == (0.01, "default")
    touching = next(s for s in rewrite_passes(p, colour=True) if s.name == "touching")
    assert touching.crease_m == 0.004 and touching.rim_top_m == 0.01  # the others: defaults
    short = next(s for s in reject_passes(p, colour=False) if s.name == "reject_short")
    assert short.min_share == 0.99
    # a box's lowest centimetre is more than 1 % of its points: "short" with that share
    depth = render_depth(
        [Thing("box", (0.0, 0.0), (0.08, 0.06, 0.05))], camera_pose(), noise_m=0.002, rng=0
    )
    assert len(segment_frame(depth, KINECT_SD, rng=0).ids) == 1
    res = segment_frame(depth, KINECT_SD, rng=0, params=p)
    assert len(res.ids) == 0
    assert [str(r) for r in res.rejected.rules] == ["reject_short"]
    assert str(res.rejected.reasons[0]) == "short: under 99 % of its points reach 1.0 cm"


def test_a_board_rules_threshold_reaches_it():
    from ecgrasp.segment.standing import board_rules

    p = load_config(text="[segment.reject_rim]\nrim_share = 0.5\n", name="r").segment()
    _, on_board = board_rules(
        max_foot_m=0.04, beyond_m=0.03, rim_top_m=0.03, plane_threshold_m=0.01,
        height_min_m=0.006, tuning=p.tuning,
    )  # fmt: skip
    assert next(s for s in on_board if s.name == "reject_rim").rim_share == 0.5


def test_the_config_command_lists_every_pass_threshold():
    from typer.testing import CliRunner

    from ecgrasp.config_meaning import meaning_of
    from ecgrasp_cli.app import app

    r = CliRunner().invoke(app, ["config"])
    assert r.exit_code == 0
    lines = r.stdout.splitlines()
    at = lines.index("[segment.touching]")
    crease = next(ln for ln in lines[at:] if ln.startswith("  crease_m ="))
    assert (
        crease == f"  crease_m = 0.003    # default: {meaning_of('segment.touching', 'crease_m')}"
    )
    j = CliRunner().invoke(app, ["config", "--json"])
    entry = json.loads(j.stdout)["settings"]["segment.touching"]["crease_m"]
    assert entry["value"] == 0.003 and entry["source"] == "default" and entry["meaning"]


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            "[segment.reject_small]\nx = 1\n",
            r"\[segment\.reject_small\] has no thresholds of its own",
        ),
        (
            '["segment.reject_rim"]\nrim_m = 0.1\n',
            r"write it \[segment\.reject_rim\], without quotes",
        ),
        (
            "[segment]\ncrease_m = 0.004\n",
            r"a pass's own threshold: write it under \[segment\.touching\]",
        ),
        (
            "[segment.reject_below]\nring_px = -1\n",
            r"segment\.reject_below\.ring_px must be a finite",
        ),
        ("[segment.merge_rims]\nradius_range_m = [0.2, 0.015]\n", r"its low end 0\.2 is above"),
        (
            "[segment.stacked]\nface_window_m = 0\n",
            r"segment\.stacked\.face_window_m must be above 0",
        ),
    ],
)
def test_bad_pass_thresholds_are_one_line_errors(text, message):
    with pytest.raises(ConfigError, match=message):
        build_records(load_config(text=text, name="c.toml"))


def test_an_empty_pass_table_and_code_built_tuning():
    from ecgrasp.segment.params import SegmentParams

    assert load_config(text="[segment.reject_rim]\n", name="e").segment().tuning == ()
    with pytest.raises(ValueError, match="not a threshold of a segmentation pass"):
        SegmentParams(tuning=(("touching", "nope", 1.0),))
    with pytest.raises(ValueError, match="not a threshold"):  # set by the flat keys, not here
        SegmentParams(tuning=(("reject_below", "max_foot_m", 0.1),))


def test_every_pass_module_is_listed_for_its_thresholds():
    import ast
    from pathlib import Path

    from ecgrasp.segment.pass_knobs import PASS_MODULES

    folder = Path(__file__).resolve().parents[1] / "ecgrasp" / "segment" / "passes"
    with_params = sorted(
        p.stem
        for p in folder.glob("*.py")
        if any(
            isinstance(n, ast.ClassDef) and n.name == "Params"
            for n in ast.parse(p.read_text()).body
        )
    )
    assert with_params == sorted(PASS_MODULES)


def test_every_pass_threshold_at_zero_is_refused_in_one_line_or_runs():
    """Zero is a legal value for most thresholds (a share, a margin); for a cell, a window or
    a stride a pass would divide by it or step by it: those are refused (``Params.positive``)
    and every other one segments a simulated frame without an error or a warning."""
    import warnings

    from ecgrasp import simulate
    from ecgrasp.segment.pass_knobs import knobs
    from ecgrasp.segment.segmenter import segment_frame

    scene = simulate.random_layout(8, rng=1000, gap_range_m=(0.01, 0.03))
    f = simulate.render_frame(scene, rng=1000)
    refused = []
    for k in knobs():
        if isinstance(k.default, bool):
            continue
        zero = (0, 0) if isinstance(k.default, tuple) else 0
        text = f"[segment.{k.table}]\n{k.key} = {list(zero) if isinstance(zero, tuple) else 0}\n"
        try:
            p = build_records(load_config(text=text, name="z.toml"))["segment"]
        except ConfigError as err:
            assert k.positive and "\n" not in str(err) and "must be above 0" in str(err), k
            refused.append(k.key)
            continue
        assert not k.positive, k
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            segment_frame(f.depth_m, f.intrinsics, rng=0, rgb=f.color_rgb, params=p)
    assert "face_window_m" in refused and "window_px" in refused
