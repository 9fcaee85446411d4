"""Cold process wall times: `ecgrasp --help` (budget 0.5 s) and a whole plan.

Baseline side by side: `python -c pass` (the interpreter's own start-up) in the same run. Then
`ecgrasp place sample_data/experiment3.mcap` (a 3-frame log, fused) in a new process each time,
three ways interleaved run by run: with the detector as users run it (the default backend,
onnxruntime on the shipped ONNX model), with the detector on the torch backend (the earlier
default, `[detect] backend = "torch"`), and with `--no-detect`. Issue 18's targets: ≤ 1.0 s
cold with the detector, and ≤ 1.3x the `--no-detect` run.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
EXE = Path(sys.executable).parent / "ecgrasp"


# as a user's shell runs it: Python keeps the compiled bytecode of ecgrasp's modules, as a
# `pip install` or a first run writes it. This development machine sets PYTHONDONTWRITEBYTECODE,
# under which every module of ours is compiled from source at every start (0.3-0.5 s of a cold
# plan); `_compile_bytecode` writes it first, as `make setup` does.
ENV = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}


def _compile_bytecode() -> None:
    subprocess.run(
        [
            sys.executable,
            "-m",
            "compileall",
            "-q",
            str(ROOT / "ecgrasp"),
            str(ROOT / "ecgrasp_cli"),
        ],
        check=True,
        stdout=subprocess.DEVNULL,
        env=ENV,
    )


def _run(cmd: list[str]) -> None:
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=ENV)


def _median_wall_s(cmd: list[str], repeats: int) -> float:
    _run(cmd)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        _run(cmd)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def _place_cold(repeats: int) -> dict[str, float]:
    import tempfile

    log = ROOT / "sample_data" / "experiment3.mcap"
    with tempfile.TemporaryDirectory() as tmp:
        torch_cfg = Path(tmp) / "torch.toml"
        torch_cfg.write_text('[detect]\nbackend = "torch"\n')
        base = [str(EXE), "place", str(log), "-o", str(Path(tmp) / "p.json"), "--overwrite"]
        cases = {
            "detector (onnxruntime, default)": base,
            "detector (torch backend)": [*base, "--config", str(torch_cfg)],
            "--no-detect": [*base, "--no-detect"],
        }
        times: dict[str, list[float]] = {k: [] for k in cases}
        for cmd in cases.values():
            _run(cmd)  # untimed: the page cache holds the libraries, as on a user's second run
        for _ in range(repeats):
            for k, cmd in cases.items():
                t0 = time.perf_counter()
                _run(cmd)
                times[k].append(time.perf_counter() - t0)
    return {k: statistics.median(v) for k, v in times.items()}


def main() -> None:
    repeats = 11
    _compile_bytecode()
    help_s = _median_wall_s([str(EXE), "--help"], repeats)
    python_s = _median_wall_s([sys.executable, "-c", "pass"], repeats)
    place = _place_cold(7)
    print(f"{'command':<28}{'median wall (ms)':>18}")
    print(f"{'python -c pass':<28}{python_s * 1e3:>18.1f}")
    print(f"{'ecgrasp --help':<28}{help_s * 1e3:>18.1f}")
    print(
        f"ratio ecgrasp/python: {help_s / python_s:.2f}x; budget 500 ms: "
        f"{'met' if help_s < 0.5 else 'NOT met'}"
    )
    print(f"\n{'place experiment3.mcap, cold':<36}{'median wall (s)':>16}")
    for k, v in place.items():
        print(f"{k:<36}{v:>16.2f}")
    ratio = place["detector (onnxruntime, default)"] / place["--no-detect"]
    print(
        f"detector / --no-detect: {ratio:.2f}x (target <= 1.3x); torch backend / default: "
        f"{place['detector (torch backend)'] / place['detector (onnxruntime, default)']:.2f}x"
    )
    out = ROOT / "bench" / "results" / "cli.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(
        json.dumps(
            {
                "repeats": repeats,
                "help_median_s": help_s,
                "python_median_s": python_s,
                "place_cold_median_s": place,
                "place_detector_over_no_detect": ratio,
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
