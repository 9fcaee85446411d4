"""Rerun stays optional at import time: only ecgrasp.viz modules import it, and lazily."""

from __future__ import annotations

import subprocess
import sys

CODE = r"""
import importlib, pkgutil, sys
import ecgrasp, ecgrasp_cli
names = []
for pkg in (ecgrasp, ecgrasp_cli):
    for m in pkgutil.walk_packages(pkg.__path__, pkg.__name__ + "."):
        if m.name.startswith("ecgrasp.viz."):
            continue
        names.append(m.name)
failed = []
for n in names:
    try:
        importlib.import_module(n)
    except Exception as e:  # an optional dependency of someone else's module
        failed.append(f"{n}: {type(e).__name__}")
    if "rerun" in sys.modules:
        print("RERUN", n)
        break
print("MODULES", len(names))
# the viz package itself and its pure modules do not need rerun either
import ecgrasp.viz, ecgrasp.viz.colors, ecgrasp.viz.entities
import ecgrasp.viz.view, ecgrasp.viz.recording, ecgrasp.viz.log_objects
print("AFTER_VIZ", "rerun" in sys.modules)
"""


def test_no_module_outside_viz_imports_rerun():
    out = subprocess.run([sys.executable, "-c", CODE], capture_output=True, text=True, check=True)
    lines = out.stdout.splitlines()
    assert not [line for line in lines if line.startswith("RERUN")], out.stdout
    n = int(next(line for line in lines if line.startswith("MODULES")).split()[1])
    assert n > 20  # the walk really saw the package
    assert "AFTER_VIZ False" in lines
