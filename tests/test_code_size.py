"""The size limits of issue 19: no module over 400 lines in ``ecgrasp/segment`` and
``ecgrasp/place``, and no function over 80 lines (from its ``def`` to its last line, docstring
and comments included) in ``ecgrasp/segment``: a module or function past them is split by
meaning before it lands."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1] / "ecgrasp"
MAX_MODULE_LINES = 400
MAX_FUNCTION_LINES = 80


def _modules(package: str) -> list[Path]:
    return sorted((ROOT / package).rglob("*.py"))


@pytest.mark.parametrize("package", ["segment", "place"])
def test_no_module_over_400_lines(package):
    long = {
        str(p.relative_to(ROOT)): n
        for p in _modules(package)
        if (n := len(p.read_text().splitlines())) > MAX_MODULE_LINES
    }
    assert long == {}


def test_no_function_over_80_lines_in_segment():
    long = {}
    for p in _modules("segment"):
        for node in ast.walk(ast.parse(p.read_text())):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                n = node.end_lineno - node.lineno + 1
                if n > MAX_FUNCTION_LINES:
                    long[f"{p.relative_to(ROOT)}:{node.name}"] = n
    assert long == {}


def test_the_limits_see_a_long_function():
    # the measure itself: a 90-line function counts as 90
    src = "def f():\n" + "    x = 1\n" * 89
    (node,) = ast.parse(src).body
    assert node.end_lineno - node.lineno + 1 == 90 > MAX_FUNCTION_LINES
