"""Tests stand alone: without ../shared the ``realdata`` tests skip (one line each, a count in the
summary) and none fails; no test turns the project's own code into a skip."""

from __future__ import annotations

import ast
import os
import re
import subprocess
import sys
from pathlib import Path

import shared_data

ROOT = Path(__file__).resolve().parents[1]
TESTS = ROOT / "tests"


def _pytest(shared: Path, *args: str) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if not k.startswith("PYTEST_")}
    env[shared_data.ENV_VAR] = str(shared)
    return subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", *args],
        capture_output=True,
        text=True,
        cwd=ROOT,
        env=env,
        timeout=300,
    )


def _skip_lines(out: str) -> list[str]:
    return [ln for ln in out.splitlines() if ln.startswith("SKIPPED")]


def test_realdata_tests_skip_with_one_line_and_a_count_when_shared_is_missing(tmp_path):
    missing = tmp_path / "no-shared"
    r = _pytest(missing, "tests/io/test_io_log_reader.py", "-k", "real_logs or real_openni")
    out = r.stdout
    assert r.returncode == 0, out + r.stderr
    assert re.search(r"^4 skipped, \d+ deselected", out, re.M), out
    reason = (
        f"realdata: ${shared_data.ENV_VAR} not found at {missing} "
        f"(set {shared_data.ENV_VAR}; see docs/testing.md)"
    )
    lines = _skip_lines(out)
    assert lines and all(ln.endswith(reason) for ln in lines), out
    summary = [ln for ln in out.splitlines() if ln.startswith("realdata: ")]
    assert summary == [
        f"realdata: 4 tests skipped, ${shared_data.ENV_VAR} not found at {missing} "
        f"(set {shared_data.ENV_VAR}; see docs/testing.md)"
    ], out


def test_a_test_needing_the_reference_detector_names_that_folder(tmp_path):
    (tmp_path / "realdata").mkdir()  # realdata "there", reference/detector not
    r = _pytest(tmp_path, "tests/detect/test_det_cli.py", "-k", "classes_filter_and_npz")
    out = r.stdout
    assert r.returncode == 0, out + r.stderr
    assert re.search(r"^1 skipped, \d+ deselected", out, re.M), out
    gone = tmp_path / "reference" / "detector"
    (line,) = _skip_lines(out)
    assert line.endswith(
        f"realdata: ${shared_data.ENV_VAR}/reference/detector not found at {gone} "
        f"(set {shared_data.ENV_VAR}; see docs/testing.md)"
    ), out


def test_the_summary_says_nothing_when_no_realdata_test_is_skipped(tmp_path):
    r = _pytest(tmp_path / "no-shared", "tests/field/test_field_ellipse.py")
    assert r.returncode == 0, r.stdout + r.stderr
    assert "skipped" not in r.stdout and "realdata" not in r.stdout


def test_no_test_turns_the_projects_own_code_into_a_skip():
    """``pytest.importorskip("ecgrasp...")`` hides a broken import as a skip: import it."""
    offenders = []
    for path in sorted(TESTS.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            if not (isinstance(node, ast.Call) and node.args):
                continue
            func = node.func
            name = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", "")
            arg = node.args[0]
            if (
                name == "importorskip"
                and isinstance(arg, ast.Constant)
                and isinstance(arg.value, str)
                and arg.value.split(".")[0] in ("ecgrasp", "ecgrasp_cli")
            ):
                offenders.append(f"{path.relative_to(ROOT)}:{node.lineno}: {arg.value}")
    assert offenders == []


def test_every_test_module_reaches_shared_only_through_shared_data():
    """A path built by hand (``.. / "shared"``) would bypass the marker and the variable."""
    pattern = re.compile(r"""["']shared["']\s*\)?\s*/|/\s*["']shared["']""")
    offenders = [
        str(p.relative_to(ROOT))
        for p in sorted(TESTS.rglob("*.py"))
        if p.name not in ("shared_data.py", "test_shared_data.py") and pattern.search(p.read_text())
    ]
    assert offenders == []
