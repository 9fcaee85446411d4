"""Batch planning over many logs: one plan per log, worker processes or a Ray cluster.

A batch never stops for one bad log: each job returns a summary record (``status`` ``ok``,
``no_interference``, ``infeasible``, ``target_not_found``, ``error`` or ``skipped``). Plans are
written atomically, so interrupting a batch (Ctrl-C, SIGTERM) leaves only complete plans, and a
re-run skips every log whose plan is newer than the log (unless ``overwrite``).
"""

from __future__ import annotations

import contextlib
import os
import signal
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from ecgrasp.errors import ConfigError

#: Statuses of a job that produced a plan.
PLANNED = ("ok", "no_interference", "infeasible", "target_not_found")
#: Suffix of the plan written for each log under the output directory.
PLAN_SUFFIX = ".plan.json"


@dataclass(frozen=True)
class BatchJob:
    """One log to plan and the plan file to write."""

    input: str
    output: str


@dataclass(frozen=True)
class JobSettings:
    """What every job of a batch shares (picklable: it travels to worker processes)."""

    config_path: str | None
    overrides: dict[str, dict[str, Any]]
    target: str | None
    frame: int | None
    detect: bool
    overwrite: bool


def expand_inputs(inputs: Sequence[str | os.PathLike]) -> list[Path]:
    """Logs named on the command line: files, rosbag2 directories, or directories of logs.

    A directory holding ``metadata.yaml`` is one rosbag2 log; any other directory contributes
    its ``*.mcap`` and ``*.bag`` files and its rosbag2 sub-directories (one level), sorted.
    """
    out: list[Path] = []
    for raw in inputs:
        p = Path(raw)
        if p.is_dir() and not (p / "metadata.yaml").is_file():
            found = sorted(
                c
                for c in p.iterdir()
                if (c.is_file() and c.suffix.lower() in (".mcap", ".bag"))
                or (c.is_dir() and (c / "metadata.yaml").is_file())
            )
            if not found:
                raise ConfigError(
                    f"{p} is a directory with no .mcap/.bag logs or rosbag2 bags in it"
                )
            out.extend(found)
        else:
            out.append(p)
    seen: set[Path] = set()
    unique = []
    for p in out:
        key = p.resolve()
        if key not in seen:
            seen.add(key)
            unique.append(p)
    return unique


def plan_path_for(log: Path, out_dir: Path) -> Path:
    """``out_dir/<log name without suffix>.plan.json`` (a rosbag2 directory: its name)."""
    stem = log.name if log.is_dir() else log.stem
    return out_dir / f"{stem}{PLAN_SUFFIX}"


def make_jobs(logs: Sequence[Path], out_dir: Path) -> list[BatchJob]:
    """One job per log; two logs that would write the same plan file are refused."""
    jobs = [BatchJob(str(p), str(plan_path_for(p, out_dir))) for p in logs]
    outputs: dict[str, str] = {}
    for j in jobs:
        if j.output in outputs:
            raise ConfigError(
                f"{outputs[j.output]} and {j.input} would both write {j.output}; "
                "rename one or plan them into different directories"
            )
        outputs[j.output] = j.input
    return jobs


def _mtime(p: Path) -> float:
    if p.is_dir():
        return max((f.stat().st_mtime for f in p.rglob("*") if f.is_file()), default=0.0)
    return p.stat().st_mtime


def is_up_to_date(job: BatchJob) -> bool:
    """The plan exists and is newer than its log."""
    out, inp = Path(job.output), Path(job.input)
    try:
        return out.is_file() and inp.exists() and out.stat().st_mtime >= _mtime(inp)
    except OSError:
        return False


def _terminate_as_interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt(f"signal {signum}")


#: Set in a worker process by its first SIGTERM: jobs still queued to it do not start.
_STOPPING = False


def _worker_stop(signum: int, frame: Any) -> None:
    # SystemExit unwinds the job (the atomic writer removes its temporary file) and ends an
    # idle worker without a traceback; further SIGTERMs are ignored, as a process-group kill
    # (timeout, systemd, Slurm) and the parent's terminate() both send one.
    global _STOPPING
    _STOPPING = True
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    raise SystemExit(128 + signum)


def _worker_init() -> None:
    # Ctrl-C is handled by the parent, which cancels the batch and terminates the workers.
    signal.signal(signal.SIGTERM, _worker_stop)
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def run_job(job: BatchJob, settings: JobSettings) -> dict[str, Any]:
    """Plan one log; never raises for bad input: the record says what happened."""
    from ecgrasp.config import load_config
    from ecgrasp.errors import EcgraspError
    from ecgrasp.stages.pipeline import run_pipeline
    from ecgrasp.stages.place import write_plan

    if _STOPPING:
        raise SystemExit(143)
    t0 = time.perf_counter()
    rec: dict[str, Any] = {"input": job.input, "output": job.output}
    try:
        cfg = load_config(settings.config_path)
        for section, values in settings.overrides.items():
            cfg = cfg.with_overrides(section, **values)
        result = run_pipeline(
            job.input,
            config=cfg,
            target=settings.target,
            frame=settings.frame,
            detect=settings.detect,
        )
        write_plan(job.output, result.plan, overwrite=settings.overwrite)
        plan = result.plan
        rec.update(
            status=plan["status"],
            reason=plan["reason"],
            moves=len(plan["moves"]),
            target_id=plan["target_id"],
        )
    except EcgraspError as err:
        rec.update(status="error", reason=str(err))
    except (KeyboardInterrupt, SystemExit):
        raise
    except Exception as err:  # a bug, but one log must not stop the batch
        rec.update(status="error", reason=f"unexpected {type(err).__name__}: {err}")
    rec["elapsed_s"] = round(time.perf_counter() - t0, 3)
    return rec


def run_batch(
    jobs: Sequence[BatchJob],
    settings: JobSettings,
    *,
    workers: int = 1,
    executor: str = "process",
    address: str | None = None,
    on_result: Callable[[dict[str, Any]], None] | None = None,
) -> list[dict[str, Any]]:
    """Run every job; returns one record per job, in job order.

    Parameters
    ----------
    jobs : sequence of BatchJob
    settings : JobSettings
    workers : int
        Worker processes (``process`` executor; 1 = in this process).
    executor : {"process", "ray"}
        ``ray`` sends each job to a Ray cluster (``address``; default: a local Ray instance);
        it needs ``pip install ecgrasp[ray]``.
    on_result : callable, optional
        Called with each record as it completes (progress display, JSON Lines output).
    """
    if workers < 1:
        raise ConfigError(f"--jobs must be >= 1, got {workers}")
    if executor not in ("process", "ray"):
        raise ConfigError(f"--executor must be process or ray, got {executor!r}")
    results: dict[int, dict[str, Any]] = {}
    todo: list[int] = []
    for k, job in enumerate(jobs):
        if not settings.overwrite and is_up_to_date(job):
            results[k] = {**asdict(job), "status": "skipped", "reason": "plan is up to date"}
            if on_result:
                on_result(results[k])
        else:
            todo.append(k)
    if todo:
        settings_run = settings
        if not settings.overwrite:
            # an out-of-date plan is replaced: the user asked for it to be re-made
            settings_run = JobSettings(**{**asdict(settings), "overwrite": True})
        runner = _run_ray if executor == "ray" else _run_processes
        for k, rec in runner([jobs[k] for k in todo], todo, settings_run, workers, address):
            results[k] = rec
            if on_result:
                on_result(rec)
    return [results[k] for k in range(len(jobs))]


def _run_processes(
    jobs: list[BatchJob],
    keys: list[int],
    settings: JobSettings,
    workers: int,
    address: str | None,
) -> Iterator[tuple[int, dict[str, Any]]]:
    if workers == 1 or len(jobs) == 1:
        with _sigterm_as_interrupt():
            for k, job in zip(keys, jobs, strict=True):
                yield k, run_job(job, settings)
        return
    import multiprocessing as mp
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    ctx = mp.get_context("spawn")  # no inherited torch/open3d thread state
    pool = ProcessPoolExecutor(
        max_workers=min(workers, len(jobs)), mp_context=ctx, initializer=_worker_init
    )
    try:
        with _sigterm_as_interrupt():
            pending = {
                pool.submit(run_job, job, settings): k for k, job in zip(keys, jobs, strict=True)
            }
            while pending:
                done, _ = wait(pending, return_when=FIRST_COMPLETED)
                for fut in done:
                    k = pending.pop(fut)
                    try:
                        rec = fut.result()
                    except Exception as err:  # a worker died (out of memory, killed)
                        rec = {
                            **asdict(jobs[keys.index(k)]),
                            "status": "error",
                            "reason": f"worker failed: {type(err).__name__}: {err}",
                        }
                    yield k, rec
    except BaseException:
        # Cancel what has not started; ask running workers to stop (their atomic writers
        # remove their temporary files), then wait for them.
        for p in list(getattr(pool, "_processes", {}).values()):
            with contextlib.suppress(Exception):
                p.terminate()
        pool.shutdown(wait=True, cancel_futures=True)
        raise
    pool.shutdown(wait=True)


def _run_ray(
    jobs: list[BatchJob],
    keys: list[int],
    settings: JobSettings,
    workers: int,
    address: str | None,
) -> Iterator[tuple[int, dict[str, Any]]]:
    try:
        import ray
    except ImportError as err:
        raise ConfigError(
            "--executor ray needs Ray: pip install 'ecgrasp[ray]' (or pip install ray)"
        ) from err
    started_here = not ray.is_initialized()
    if started_here:
        kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False}
        if address:
            kwargs["address"] = address
        else:
            kwargs["num_cpus"] = workers
        try:
            ray.init(**kwargs)
        except Exception as err:
            raise ConfigError(f"cannot start or join Ray ({address or 'local'}): {err}") from err
    try:
        remote = ray.remote(num_cpus=1)(run_job)
        refs = {remote.remote(job, settings): k for k, job in zip(keys, jobs, strict=True)}
        pending = list(refs)
        with _sigterm_as_interrupt():
            try:
                while pending:
                    done, pending = ray.wait(pending, num_returns=1)
                    for ref in done:
                        k = refs[ref]
                        try:
                            rec = ray.get(ref)
                        except Exception as err:
                            rec = {
                                **asdict(jobs[keys.index(k)]),
                                "status": "error",
                                "reason": f"ray task failed: {type(err).__name__}: {err}",
                            }
                        yield k, rec
            except BaseException:
                for ref in pending:
                    with contextlib.suppress(Exception):
                        ray.cancel(ref, force=True)
                raise
    finally:
        if started_here:
            ray.shutdown()


@contextlib.contextmanager
def _sigterm_as_interrupt() -> Iterator[None]:
    """Within the block, SIGTERM raises KeyboardInterrupt (only in the main thread)."""
    try:
        old = signal.signal(signal.SIGTERM, _terminate_as_interrupt)
    except ValueError:  # not the main thread
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)
