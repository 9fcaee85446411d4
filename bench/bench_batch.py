"""A batch of 20 simulated logs with one corrupt log among them, ``--jobs 1`` vs ``--jobs 2``.

``--logs`` (default 20) logs in one directory: ``--logs - 1`` seeded random scenes
(``random_layout(5, rng=seed)``, ``--frames`` frames each) and one corrupt MCAP (a valid magic
followed by random bytes). The batch is the user's command, run as a subprocess::

    ecgrasp place DIR -o PLANS --json --jobs N --no-detect --target id:1

(with ``--detect``: the detector runs and the target comes from each log's metadata; without
it the metadata target is found by position and can miss when two objects merge, so ``id:1``).
Every run must exit 1, write exactly ``--logs - 1`` plans (each one valid JSON), and report
the corrupt log with ``status: error`` in its JSON line; the script checks that and exits 1
otherwise. Wall times (medians over ``--repeats`` runs, each into a fresh output directory) are
printed side by side with the ratio ``jobs 1 / jobs 2``, and written to
``bench/results/batch.json``.

Run: ``.venv/bin/python bench/bench_batch.py [--repeats 2] [--detect] [--config FILE]``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
ECGRASP = str(Path(sys.executable).parent / "ecgrasp")


def make_dataset(d: Path, *, n_logs: int, frames: int) -> Path:
    """``n_logs - 1`` simulated logs and ``corrupt.mcap`` in ``d``."""
    from ecgrasp.simulate import random_layout
    from ecgrasp.simulate.recorder import record_scene

    d.mkdir(parents=True, exist_ok=True)
    for seed in range(n_logs - 1):
        record_scene(
            random_layout(5, rng=seed), d / f"scene_{seed:02d}.mcap", frames=frames, seed=seed
        )
    (d / "corrupt.mcap").write_bytes(b"\x89MCAP0\r\n" + os.urandom(4000))
    return d


def run_batch(data: Path, out: Path, *, jobs: int, detect: bool, config: Path | None) -> dict:
    cmd = [ECGRASP, "place", str(data), "-o", str(out), "--json", "--jobs", str(jobs)]
    if config is not None:
        cmd += ["--config", str(config)]
    if not detect:
        cmd += ["--no-detect", "--target", "id:1"]
    t0 = time.perf_counter()
    r = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    lines = [json.loads(x) for x in r.stdout.splitlines() if x.strip()]
    plans = sorted(out.glob("*.plan.json"))
    for p in plans:
        json.loads(p.read_text())  # every plan is complete JSON
    errors = [x for x in lines if x.get("status") == "error"]
    return {
        "jobs": jobs,
        "wall_s": wall,
        "exit_code": r.returncode,
        "plans": len(plans),
        "json_lines": len(lines),
        "errors": [{"input": Path(x["input"]).name, "reason": x.get("reason")} for x in errors],
        "statuses": sorted({x.get("status") for x in lines}),
        "stderr_tail": r.stderr.strip().splitlines()[-1:] if r.stderr.strip() else [],
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--logs", type=int, default=20, help="logs in the batch, one corrupt")
    ap.add_argument("--frames", type=int, default=5, help="frames per simulated log")
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--detect", action="store_true", help="run the SSD detector too")
    ap.add_argument("--config", type=Path, default=None, help="TOML configuration for place")
    ap.add_argument("--out", type=Path, default=ROOT / "bench" / "results" / "batch.json")
    args = ap.parse_args()

    problems: list[str] = []
    runs: dict[int, list[dict]] = {1: [], 2: []}
    with tempfile.TemporaryDirectory(prefix="bench_batch_") as tmp:
        t0 = time.perf_counter()
        data = make_dataset(Path(tmp) / "logs", n_logs=args.logs, frames=args.frames)
        t_make = time.perf_counter() - t0
        for rep in range(args.repeats):
            for jobs in (1, 2):
                out = Path(tmp) / f"plans_j{jobs}_r{rep}"
                rec = run_batch(data, out, jobs=jobs, detect=args.detect, config=args.config)
                runs[jobs].append(rec)
                print(
                    f"  jobs {jobs} repeat {rep + 1}: {rec['wall_s']:.1f} s, exit "
                    f"{rec['exit_code']}, {rec['plans']} plans",
                    file=sys.stderr,
                    flush=True,
                )
                if rec["exit_code"] != 1:
                    problems.append(f"jobs {jobs}: exit {rec['exit_code']}, expected 1")
                if rec["plans"] != args.logs - 1:
                    problems.append(f"jobs {jobs}: {rec['plans']} plans, expected {args.logs - 1}")
                if [e["input"] for e in rec["errors"]] != ["corrupt.mcap"]:
                    problems.append(f"jobs {jobs}: errors reported {rec['errors']}")
                if rec["json_lines"] != args.logs:
                    problems.append(f"jobs {jobs}: {rec['json_lines']} JSON lines")

    med = {j: statistics.median(r["wall_s"] for r in runs[j]) for j in runs}
    print(
        f"\nbatch of {args.logs} logs ({args.logs - 1} simulated x {args.frames} frames + 1 "
        f"corrupt), detector {'on' if args.detect else 'off'}, {args.repeats} repeats"
    )
    print(f"{'':<10} {'median wall s':>14} {'s/log':>7} {'plans':>6} {'exit':>5}")
    for j in runs:
        last = runs[j][-1]
        print(
            f"jobs {j:<5} {med[j]:>14.1f} {med[j] / args.logs:>7.2f} {last['plans']:>6} "
            f"{last['exit_code']:>5}"
        )
    print(f"ratio jobs 1 / jobs 2: {med[1] / med[2]:.2f} (2 shared cores)")
    err = runs[1][-1]["errors"]
    print(f"reported: {err[0]['input']}: {err[0]['reason']}" if err else "reported: nothing")
    result = {
        "topic": "batch",
        "logs": args.logs,
        "frames_per_log": args.frames,
        "detector": args.detect,
        "config": None if args.config is None else str(args.config),
        "repeats": args.repeats,
        "dataset_seconds": round(t_make, 1),
        "median_wall_s": {f"jobs_{j}": round(v, 2) for j, v in med.items()},
        "ratio_jobs1_over_jobs2": round(med[1] / med[2], 3),
        "runs": {f"jobs_{j}": r for j, r in runs.items()},
        "problems": problems,
        "note": "wall times on a shared, loaded 2-core machine; include process start-up",
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {args.out}")
    for p in problems:
        print(f"PROBLEM: {p}", file=sys.stderr)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
