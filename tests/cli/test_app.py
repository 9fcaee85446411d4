"""The command-line shell: help, exit codes, and that heavy libraries stay unimported."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ECGRASP = str(Path(sys.executable).parent / "ecgrasp")


def _heavy_modules_after(args: list[str], modules: tuple[str, ...]) -> str:
    """Which of ``modules`` a fresh interpreter has imported after running ``ecgrasp ARGS``."""
    code = (
        "import sys\n"
        "from typer.testing import CliRunner\n"
        "from ecgrasp_cli.app import app\n"
        f"r = CliRunner().invoke(app, {args!r})\n"
        "assert r.exit_code == 0, r.output\n"
        f"print(','.join(sorted(m for m in {modules!r} if m in sys.modules)))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return out.stdout.strip()


def test_help_imports_no_heavy_library():
    heavy = ("torch", "open3d", "rerun", "cv2", "mcap_ros2", "rosbags")
    assert _heavy_modules_after(["--help"], heavy) == ""


def test_every_subcommand_help_has_an_example():
    from typer.main import get_command

    from ecgrasp_cli.app import app

    group = get_command(app)
    names = list(group.commands)
    for name in names:
        r = subprocess.run([ECGRASP, name, "--help"], capture_output=True, text=True)
        assert r.returncode == 0, (name, r.stderr)
        assert "Example" in r.stdout or "example" in r.stdout, name


def test_unknown_command_is_a_usage_error():
    r = subprocess.run([ECGRASP, "no-such-command"], capture_output=True, text=True)
    assert r.returncode == 2
    assert "No such command" in r.stderr
    assert "Traceback" not in r.stderr


@pytest.mark.parametrize("flag", ["--version", "-V"])
def test_version_is_the_package_version(flag):
    from importlib.metadata import version

    import ecgrasp

    r = subprocess.run([ECGRASP, flag], capture_output=True, text=True)
    assert r.returncode == 0 and r.stderr == ""
    assert r.stdout == f"ecgrasp {ecgrasp.__version__}\n"
    # the installed metadata (pyproject.toml) and ecgrasp.__version__ (the provenance's) agree
    assert version("ecgrasp") == ecgrasp.__version__


def test_version_imports_no_heavy_library():
    heavy = ("torch", "open3d", "rerun", "cv2", "numpy", "mcap")
    assert _heavy_modules_after(["--version"], heavy) == ""


def test_version_names_a_stale_install(monkeypatch):
    import importlib.metadata

    import ecgrasp
    from ecgrasp_cli.app import version_line

    monkeypatch.setattr(importlib.metadata, "version", lambda name: "0.0.1")
    assert version_line() == (
        f"ecgrasp {ecgrasp.__version__} (the installed package metadata says 0.0.1; "
        "reinstall: pip install -e .)"
    )
