"""Run every benchmark in bench/ (``bench_*.py``) one after the other; `make bench` calls this.

Each script prints its own table and writes ``bench/results/<topic>.json``. Timings are only
comparable within one run on one machine: every script measures its baseline side by side.
"""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def main() -> int:
    scripts = sorted(HERE.glob("bench_*.py"))
    only = set(sys.argv[1:])
    failed = []
    for script in scripts:
        topic = script.stem.removeprefix("bench_")
        if only and topic not in only:
            continue
        print(f"\n=== {topic} ({script.name}) ===", flush=True)
        t0 = time.perf_counter()
        rc = subprocess.call([sys.executable, str(script)], cwd=HERE.parent)
        print(f"--- {topic}: exit {rc}, {time.perf_counter() - t0:.1f} s", flush=True)
        if rc != 0:
            failed.append(topic)
    if failed:
        print(f"\nfailed benchmarks: {', '.join(failed)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
