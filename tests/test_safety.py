"""Paths and strings from configurations and artifacts are data: never run, never expanded.

A configuration value ``$(touch X)``, a backquoted command or ``~user`` stays that literal
string (and, as a path, simply does not exist); an artifact's recorded paths are only copied;
NPZ files are read with ``allow_pickle=False`` (a pickled payload is refused, not run). The
source is scanned for the calls that could run or expand anything.
"""

from __future__ import annotations

import ast
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from ecgrasp.config import load_config
from ecgrasp.errors import ArtifactError
from ecgrasp.io.artifact import read_artifact, write_artifact
from ecgrasp_cli.app import app

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT / "sample_data" / "experiment3.mcap"
ECGRASP = str(Path(sys.executable).parent / "ecgrasp")
SOURCES = sorted([*(ROOT / "ecgrasp").rglob("*.py"), *(ROOT / "ecgrasp_cli").rglob("*.py")])


def _hostile(marker: Path) -> dict[str, str]:
    return {
        "dollar": f"$(touch {marker}_dollar)",
        "backquote": f"`touch {marker}_backquote`",
        "tilde": "~root/extrinsics.yaml",
        "env": "$HOME/${HOME}/x.yaml",
    }


def _toml(values: dict[str, str]) -> str:
    return (
        "[reader]\n"
        f"extrinsics = {json.dumps(values['dollar'])}\n"
        f"color_topic = {json.dumps(values['backquote'])}\n"
        "[detect]\n"
        f"weights = {json.dumps(values['tilde'])}\n"
        "[pipeline]\n"
        f"target = {json.dumps(values['env'])}\n"
    )


def _no_markers(tmp_path: Path) -> None:
    assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith("m_")) == []


def test_config_values_stay_literal_strings(tmp_path):
    values = _hostile(tmp_path / "m")
    cfg_file = tmp_path / "c.toml"
    cfg_file.write_text(_toml(values))
    cfg = load_config(cfg_file)
    assert cfg.get("reader", "extrinsics") == values["dollar"]
    assert cfg.get("reader", "color_topic") == values["backquote"]
    assert cfg.get("detect", "weights") == values["tilde"]
    assert cfg.get("pipeline", "target") == values["env"]
    r = subprocess.run(
        [ECGRASP, "config", "--config", str(cfg_file), "--json"], capture_output=True, text=True
    )
    assert r.returncode == 0, r.stderr
    shown = json.loads(r.stdout)["settings"]
    assert shown["reader"]["extrinsics"]["value"] == values["dollar"]
    assert shown["reader"]["color_topic"]["value"] == values["backquote"]
    assert shown["detect"]["weights"]["value"] == values["tilde"]
    assert shown["pipeline"]["target"]["value"] == values["env"]
    _no_markers(tmp_path)


def test_a_hostile_extrinsics_path_is_a_missing_file_not_a_command(tmp_path):
    marker = tmp_path / "m"
    values = _hostile(marker)
    cfg_file = tmp_path / "c.toml"
    cfg_file.write_text(f"[reader]\nextrinsics = {json.dumps(values['dollar'])}\n")
    out = tmp_path / "p.json"
    r = subprocess.run(
        [
            *(ECGRASP, "place", str(SAMPLE), "--no-detect", "-t", "id:1"),
            *("--config", str(cfg_file), "-o", str(out), "--frame", "0"),
        ],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 1
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.stderr
    assert values["dollar"] in lines[0]  # named as given: nothing substituted
    assert not out.exists()
    _no_markers(tmp_path)


def test_a_tilde_path_is_not_expanded(tmp_path, monkeypatch):
    # a valid extrinsics file at ~/extrinsics.yaml with HOME pointing here: "~/..." must not
    # find it, because the string is taken literally (relative to the working directory)
    home = tmp_path / "home"
    home.mkdir()
    (home / "extrinsics.yaml").write_text(
        "T_base_from_camera: [[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]\n"
    )
    monkeypatch.setenv("HOME", str(home))
    monkeypatch.chdir(tmp_path)
    from ecgrasp.errors import ConfigError
    from ecgrasp.io.log_reader import open_log

    with (
        pytest.raises(ConfigError, match=r"~/extrinsics\.yaml"),
        open_log(SAMPLE, extrinsics_path="~/extrinsics.yaml") as log,
    ):
        next(iter(log.frames()))
    with open_log(SAMPLE, extrinsics_path=home / "extrinsics.yaml") as log:  # the real path
        assert np.allclose(next(iter(log.frames())).T_base_from_camera, np.eye(4))


def test_artifact_paths_are_copied_never_run(tmp_path):
    from ecgrasp.stages.pipeline import run_pipeline

    res = run_pipeline(SAMPLE, config=load_config(), frame=0, detect=False, target="id:1")
    art = res.artifacts["fit-ellipses"]
    hostile = f"$(touch {tmp_path / 'm_art'})"
    art.frames[0].meta["source_log"] = hostile
    art.provenance["input"]["path"] = hostile
    for suffix in (".mcap", ".npz"):
        p = tmp_path / f"objects{suffix}"
        write_artifact(p, art)
        assert read_artifact(p).frames[0].meta["source_log"] == hostile
        out = tmp_path / f"plan{suffix}.json"
        r = CliRunner().invoke(app, ["place", str(p), "-t", "id:1", "-o", str(out)])
        assert r.exit_code in (0, 3), r.output
        assert hostile in out.read_text()
    _no_markers(tmp_path)


class _Payload:
    """Pickles to a call of os.system: loading it with pickles allowed would run it."""

    def __init__(self, cmd: str) -> None:
        self.cmd = cmd

    def __reduce__(self):
        return (os.system, (self.cmd,))


def test_a_pickled_npz_payload_is_refused_not_run(tmp_path):
    marker = tmp_path / "m_pickle"
    header = {
        "stage": "fit-ellipses",
        "provenance": {},
        "frames": [{"index": 0, "log_time_ns": 0, "meta": {}}],
    }
    p = tmp_path / "evil.npz"
    np.savez(
        p,
        __ecgrasp__=np.array(json.dumps(header)),
        **{"frames/0/labels": np.array([_Payload(f"touch {marker}")], dtype=object)},
    )
    with pytest.raises(ArtifactError, match=r"cannot read NPZ artifact .*allow_pickle=False"):
        read_artifact(p)
    r = subprocess.run(
        [ECGRASP, "place", str(p), "-t", "id:1", "-o", str(tmp_path / "p.json")],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 1
    assert r.stderr.startswith("error: cannot read NPZ artifact") and "Traceback" not in r.stderr
    assert not marker.exists()


def _calls(tree: ast.AST):
    for node in ast.walk(tree):
        if isinstance(node, ast.Call):
            yield node


def _name(func: ast.expr) -> str:
    """Dotted name of a call's function (``np.load``, ``os.system``, ``eval``)."""
    parts = []
    while isinstance(func, ast.Attribute):
        parts.append(func.attr)
        func = func.value
    parts.append(func.id if isinstance(func, ast.Name) else "<expr>")  # x().eval() is not eval
    return ".".join(reversed(parts))


def _kw(call: ast.Call, name: str):
    for k in call.keywords:
        if k.arg == name:
            return k.value.value if isinstance(k.value, ast.Constant) else "<not a constant>"
    return None


def test_every_np_load_forbids_pickles_and_nothing_runs_or_expands_strings():
    assert len(SOURCES) > 50
    loads, bad = 0, []
    forbidden = {
        "eval",
        "exec",
        "os.system",
        "os.popen",
        "os.path.expanduser",
        "os.path.expandvars",
        "pickle.load",
        "pickle.loads",
        "yaml.load",
        "yaml.unsafe_load",
        "shlex.split",
    }
    for src in SOURCES:
        tree = ast.parse(src.read_text(), filename=str(src))
        rel = src.relative_to(ROOT)
        for node in ast.walk(tree):
            if isinstance(node, ast.Import | ast.ImportFrom):
                mods = [a.name for a in node.names] + [getattr(node, "module", None) or ""]
                if any(m.split(".")[0] in ("pickle", "dill", "cloudpickle") for m in mods):
                    bad.append(f"{rel}:{node.lineno}: imports a pickle module")
        for call in _calls(tree):
            name = _name(call.func)
            where = f"{rel}:{call.lineno}: {name}"
            if name in ("np.load", "numpy.load"):
                loads += 1
                if _kw(call, "allow_pickle") is not False:
                    bad.append(f"{where} without allow_pickle=False")
            elif name == "torch.load" and _kw(call, "weights_only") is not True:
                bad.append(f"{where} without weights_only=True")
            elif name in forbidden or name.endswith(".expanduser") or name.endswith(".expandvars"):
                bad.append(where)
            elif _kw(call, "shell") not in (None, False):
                bad.append(f"{where} with shell=True")
    assert loads >= 2  # the NPZ artifact reader (and artifact_stage) are found
    assert bad == []
