"""Batch planning over many logs: one plan per log, worker processes or a Ray cluster.

A batch never stops for one bad log: each job returns a summary record (``status`` ``ok``,
``no_interference``, ``infeasible``, ``target_not_found``, ``error`` or ``skipped``). Plans are
written atomically, so interrupting a batch (Ctrl-C, SIGTERM) leaves only complete plans, and a
re-run skips a log only when its existing plan was made from the same input, the same effective
parameters and the same ecgrasp version: the plan's ``made_from`` digest
(:mod:`ecgrasp.provenance_digest`) equals the one this run would record (:func:`plan_reuse`).
Any other existing plan is planned again (and ``overwrite`` re-plans every log).
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import signal
import stat
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ecgrasp.errors import ConfigError

if TYPE_CHECKING:
    from ecgrasp.config import Config

#: Statuses of a job that produced a plan.
PLANNED = ("ok", "no_interference", "infeasible", "target_not_found")
#: Suffix of the plan written for each log under the output directory.
PLAN_SUFFIX = ".plan.json"
#: The reason of a ``skipped`` record.
SAME_MADE_FROM = "plan made from the same input, parameters and ecgrasp version"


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
    #: The configuration's TOML, read once by the parent (``config_path`` then only names it):
    #: standard input or a pipe cannot be read again by each worker, and a file edited during
    #: the batch does not split it. None: each job reads ``config_path``.
    config_text: str | None = None


@dataclass(frozen=True)
class Inputs:
    """The logs found from the command line's inputs, and the entries passed over.

    Attributes
    ----------
    logs : list of Path
    skipped : list of (Path, str)
        Entries of a directory of logs that look like logs (``*.mcap``, ``*.bag``) but cannot
        be read as one, with why: a named pipe, a device, a broken link, a link loop, a
        directory without ``metadata.yaml``.
    """

    logs: list[Path]
    skipped: list[tuple[Path, str]]


def _log_entry(c: Path) -> tuple[bool, str | None]:
    """(is a log, why it is skipped) for an entry of a directory of logs; (False, None) for
    an entry that is no log at all (a README, a plan)."""
    from ecgrasp.io.input_path import special_kind

    looks = c.suffix.lower() in (".mcap", ".bag")
    try:
        mode = c.stat().st_mode
    except OSError as err:
        if not looks:
            return False, None
        return False, "a link loop" if err.errno == errno.ELOOP else "a broken link"
    kind = special_kind(mode)
    if kind is not None:
        return False, kind if looks else None
    if stat.S_ISDIR(mode):
        if (c / "metadata.yaml").is_file():
            return True, None
        return False, "a directory without metadata.yaml" if looks else None
    return looks, None


def scan_inputs(inputs: Sequence[str | os.PathLike]) -> Inputs:
    """Logs named on the command line: files, rosbag2 directories, or directories of logs.

    A directory holding ``metadata.yaml`` is one rosbag2 log; any other directory contributes
    its ``*.mcap`` and ``*.bag`` files and its rosbag2 sub-directories (one level), sorted;
    what looks like a log there but is not a readable file is listed in ``skipped``. A path
    named on the command line is passed on as it is (opening it says what is wrong with it).
    """
    out: list[Path] = []
    skipped: list[tuple[Path, str]] = []
    for raw in inputs:
        p = Path(raw)
        if p.is_dir() and not (p / "metadata.yaml").is_file():
            found = []
            for c in sorted(p.iterdir()):
                is_log, why = _log_entry(c)
                if is_log:
                    found.append(c)
                elif why is not None:
                    skipped.append((c, why))
            if not found:
                extra = (
                    " (skipped: "
                    + "; ".join(f"{c.name}, {why}" for c, why in skipped[:5])
                    + ("; ..." if len(skipped) > 5 else "")
                    + ")"
                    if skipped
                    else ""
                )
                raise ConfigError(
                    f"{p} is a directory with no .mcap/.bag logs or rosbag2 bags in it{extra}"
                )
            out.extend(found)
        else:
            out.append(p)
    seen: set[Path] = set()
    unique = []
    for p in out:
        try:
            key = p.resolve()
        except (OSError, RuntimeError):  # a link loop (RuntimeError before Python 3.13)
            key = p.absolute()
        if key not in seen:
            seen.add(key)
            unique.append(p)
    return Inputs(unique, skipped)


def expand_inputs(inputs: Sequence[str | os.PathLike]) -> list[Path]:
    """:func:`scan_inputs`' logs."""
    return scan_inputs(inputs).logs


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


def effective_config(settings: JobSettings) -> Config:
    """The configuration every job plans with: ``settings.config_path`` + ``overrides``.

    The one place a batch loads it, for the jobs and for deciding which plans to reuse, so that
    both see the same values.
    """
    from ecgrasp.config import load_config

    if settings.config_text is None:
        cfg = load_config(settings.config_path)
    else:
        cfg = load_config(text=settings.config_text, name=settings.config_path)
    for section, values in settings.overrides.items():
        try:
            cfg = cfg.with_overrides(section, **values)
        except KeyError as err:
            raise ConfigError(f"unknown override: {err.args[0]}") from err
    return cfg


def expected_made_from(job: BatchJob, settings: JobSettings, config: Config) -> dict[str, Any]:
    """The ``made_from`` record the plan of ``job`` would carry (``config``: the effective one)."""
    from ecgrasp.provenance_digest import made_from

    return made_from(
        job.input,
        config=config,
        target=settings.target,
        frame=settings.frame,
        detect=settings.detect,
    )


@dataclass(frozen=True)
class PlanReuse:
    """Whether a job's existing plan can be kept, and why (or why not)."""

    #: The plan file was made from what this run would plan from: skip the job.
    up_to_date: bool
    #: One line: :data:`SAME_MADE_FROM`, or what differs ("input changed", ...).
    reason: str
    #: A plan file was there (re-planning replaces it).
    existing: bool


def plan_reuse(job: BatchJob, expected: dict[str, Any]) -> PlanReuse:
    """Compare the plan file of ``job`` with the ``made_from`` record this run would write.

    Parameters
    ----------
    job : BatchJob
    expected : dict
        :func:`expected_made_from` of the job.

    Returns
    -------
    PlanReuse
        Up to date only when the plan file parses as ``ecgrasp.plan/1``, has ``made_from`` and
        its ``digest`` equals ``expected["digest"]``; plans without the record (made by an
        older ecgrasp), unreadable ones and different digests are planned again.
    """
    from ecgrasp.place.plan import validate_plan
    from ecgrasp.provenance_digest import MADE_FROM_KEY, what_changed

    out = Path(job.output)
    if not out.is_file():
        return PlanReuse(False, "no plan yet", existing=out.exists())
    try:
        plan = json.loads(out.read_text(encoding="utf-8"))
        validate_plan(plan)
    except (OSError, ValueError, TypeError) as err:  # JSON, UTF-8 and schema errors included
        return PlanReuse(False, f"existing plan is unreadable or invalid: {err}", existing=True)
    old = plan.get(MADE_FROM_KEY)
    if not isinstance(old, dict) or not isinstance(old.get("digest"), str):
        return PlanReuse(
            False,
            f"existing plan records no {MADE_FROM_KEY} (made by an older ecgrasp)",
            existing=True,
        )
    if old["digest"] == expected["digest"]:
        return PlanReuse(True, SAME_MADE_FROM, existing=True)
    return PlanReuse(False, what_changed(old, expected), existing=True)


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


#: a plan's peak memory: a base (libraries, the detector) plus bytes per pixel of the frame
#: (measured: 0.2 GB at 0.3 Mpx, 1.13 GB at 11 Mpx; README, issue 20's note)
PLAN_BASE_BYTES = 180e6
PLAN_BYTES_PER_PIXEL = 86.0


def workers_within_budget(
    jobs: int, *, max_image_pixels: int, budget_gb: float | None
) -> tuple[int, str | None]:
    """How many workers fit the memory budget: ``(workers, why fewer)``, ``why`` None when
    all ``jobs`` fit. Each worker may peak at ``PLAN_BASE_BYTES + PLAN_BYTES_PER_PIXEL *
    max_image_pixels``; the budget defaults to 80 % of the machine's physical memory."""
    per_worker = PLAN_BASE_BYTES + PLAN_BYTES_PER_PIXEL * max_image_pixels
    if budget_gb is None:
        try:
            total = os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
        except (ValueError, OSError, AttributeError):
            return jobs, None
        budget = 0.8 * total
        source = f"80 % of this machine's {total / 1e9:.1f} GB"
    else:
        if not budget_gb > 0:
            raise ConfigError(f"pipeline.memory_budget_gb must be > 0, got {budget_gb}")
        budget = budget_gb * 1e9
        source = "pipeline.memory_budget_gb"
    fit = max(1, int(budget // per_worker))
    if fit >= jobs:
        return jobs, None
    return fit, (
        f"--jobs {jobs} would need up to {jobs * per_worker / 1e9:.1f} GB ({per_worker / 1e9:.2f}"
        f" GB a worker for frames up to {max_image_pixels / 1e6:.1f} Mpx); running {fit} at a "
        f"time within the memory budget of {budget / 1e9:.1f} GB ({source})"
    )


def _worker_init(parent_pid: int | None = None) -> None:
    # Ctrl-C is handled by the parent, which cancels the batch and terminates the workers.
    signal.signal(signal.SIGTERM, _worker_stop)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _die_with_parent(parent_pid)


def _die_with_parent(parent_pid: int | None) -> None:
    """Ask Linux to send this worker SIGTERM when its parent dies (``kill -9`` of the batch
    leaves no workers planning on): ``prctl(PR_SET_PDEATHSIG)``. Elsewhere nothing is done;
    the pool's own pipes end idle workers there."""
    import ctypes
    import ctypes.util
    import sys

    if not sys.platform.startswith("linux"):
        return
    pr_set_pdeathsig = 1
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        libc.prctl(pr_set_pdeathsig, signal.SIGTERM, 0, 0, 0)
    except (OSError, AttributeError):
        return
    if parent_pid is not None and os.getppid() != parent_pid:
        raise SystemExit(143)  # the parent died before the request was made


def run_job(job: BatchJob, settings: JobSettings) -> dict[str, Any]:
    """Plan one log; never raises for bad input: the record says what happened."""
    from ecgrasp.errors import EcgraspError
    from ecgrasp.provenance_digest import MADE_FROM_KEY
    from ecgrasp.stages.pipeline import run_pipeline
    from ecgrasp.stages.place import write_plan

    if _STOPPING:
        raise SystemExit(143)
    t0 = time.perf_counter()
    rec: dict[str, Any] = {"input": job.input, "output": job.output}
    try:
        cfg = effective_config(settings)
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
            digest=plan[MADE_FROM_KEY]["digest"],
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

    Returns
    -------
    list of dict
        ``input``, ``output``, ``status``, ``reason`` and, for a planned log, ``moves``,
        ``target_id``, ``digest`` (the plan's ``made_from`` digest), ``elapsed_s``. A skipped
        log's ``reason`` is :data:`SAME_MADE_FROM` and its ``digest`` the plan's; a log whose
        existing plan was made again has ``replan_reason`` (:attr:`PlanReuse.reason`, or
        "overwrite asked").
    """
    if workers < 1:
        raise ConfigError(f"--jobs must be >= 1, got {workers}")
    if executor not in ("process", "ray"):
        raise ConfigError(f"--executor must be process or ray, got {executor!r}")
    results: dict[int, dict[str, Any]] = {}
    todo: list[int] = []
    replanned: dict[int, str] = {}  # why an existing plan is made again
    config = None if settings.overwrite else effective_config(settings)
    for k, job in enumerate(jobs):
        if config is None:
            if Path(job.output).exists():
                replanned[k] = "overwrite asked"
            todo.append(k)
            continue
        expected = expected_made_from(job, settings, config)
        reuse = plan_reuse(job, expected)
        if reuse.up_to_date:
            results[k] = {
                **asdict(job),
                "status": "skipped",
                "reason": reuse.reason,
                "digest": expected["digest"],
            }
            if on_result:
                on_result(results[k])
        else:
            if reuse.existing:
                replanned[k] = reuse.reason
            todo.append(k)
    if todo:
        settings_run = settings
        if not settings.overwrite:
            # an out-of-date plan is replaced: the user asked for it to be re-made
            settings_run = JobSettings(**{**asdict(settings), "overwrite": True})
        runner = _run_ray if executor == "ray" else _run_processes
        for k, rec in runner([jobs[k] for k in todo], todo, settings_run, workers, address):
            if k in replanned:
                rec = {**rec, "replan_reason": replanned[k]}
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
        max_workers=min(workers, len(jobs)),
        mp_context=ctx,
        initializer=_worker_init,
        initargs=(os.getpid(),),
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
