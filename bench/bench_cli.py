"""Wall time of `ecgrasp --help` (cold process start), the budget being 0.5 s.

Baseline side by side: `python -c pass` (the interpreter's own start-up) in the same run.
"""

from __future__ import annotations

import json
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
EXE = Path(sys.executable).parent / "ecgrasp"


def _median_wall_s(cmd: list[str], repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    repeats = 11
    help_s = _median_wall_s([str(EXE), "--help"], repeats)
    python_s = _median_wall_s([sys.executable, "-c", "pass"], repeats)
    print(f"{'command':<28}{'median wall (ms)':>18}")
    print(f"{'python -c pass':<28}{python_s * 1e3:>18.1f}")
    print(f"{'ecgrasp --help':<28}{help_s * 1e3:>18.1f}")
    print(
        f"ratio ecgrasp/python: {help_s / python_s:.2f}x; budget 500 ms: "
        f"{'met' if help_s < 0.5 else 'NOT met'}"
    )
    out = ROOT / "bench" / "results" / "cli.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(
        json.dumps(
            {"repeats": repeats, "help_median_s": help_s, "python_median_s": python_s}, indent=2
        )
    )


if __name__ == "__main__":
    main()
