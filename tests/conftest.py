"""Tests stand alone: those that need ``../shared`` (marked ``realdata``) skip without it.

``@pytest.mark.realdata`` needs ``../shared/realdata``; ``@pytest.mark.realdata("reference/
detector")`` the reference detector, ``@pytest.mark.realdata("realdata", "reference/detector")``
both. Where they are: tests/shared_data.py (``ECGRASP_SHARED_DIR`` overrides). A marked test
whose data is missing is skipped with one line naming the folder and where it was expected, and
the run's summary says how many were skipped for it. See docs/testing.md.
"""

from __future__ import annotations

import pytest
import shared_data


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    for item in items:
        names: list[str] = []
        for mark in item.iter_markers(shared_data.MARKER):
            names.extend(mark.args or ("realdata",))
        if not names:
            continue
        gone = shared_data.missing(tuple(dict.fromkeys(names)))
        if gone:
            item.add_marker(pytest.mark.skip(reason=shared_data.skip_reason(gone)))


def _is_realdata_skip(report: pytest.TestReport) -> bool:
    longrepr = report.longrepr
    if not (isinstance(longrepr, tuple) and len(longrepr) == 3):
        return False
    reason = str(longrepr[2]).removeprefix("Skipped: ")
    return reason.startswith(f"{shared_data.MARKER}: ")


def pytest_terminal_summary(terminalreporter, exitstatus: int, config: pytest.Config) -> None:
    skipped = [r for r in terminalreporter.stats.get("skipped", []) if _is_realdata_skip(r)]
    if not skipped:
        return
    gone = shared_data.missing(tuple(shared_data.DATASETS))
    where = shared_data.describe(gone) if gone else "its data not found"
    n = len(skipped)
    terminalreporter.write_line(
        f"{shared_data.MARKER}: {n} test{'s' if n != 1 else ''} skipped, {where} "
        f"(set {shared_data.ENV_VAR}; see docs/testing.md)"
    )
