"""The detector on a second thread: loaded while the log is read and the table plane fitted,
then run on the scene while the segmentation's geometry runs.

Loading is most of the detector's cost in a one-scene run (importing onnxruntime, reading and
checking the 18 MB model, building the session: ~0.15 s on the 2-core development box, against
~10-30 ms for the forward pass), and none of it depends on the frames; the detections are needed
only to name the objects the geometry found. onnxruntime runs, and numpy and OpenCV compute,
with the GIL released for most of that time, so on a machine with a second core the detector's
time overlaps the rest instead of adding to it. The results are the same: the thread reads
nothing the main thread writes.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from typing import TYPE_CHECKING, Any, TypeVar

if TYPE_CHECKING:
    from ecgrasp.detect.detector import Detector

T = TypeVar("T")


class DetectorLoading:
    """A detector being loaded on its own thread; :meth:`result` waits for it, :meth:`then`
    runs a function of it on that thread.

    An error while loading (a missing or corrupt model: :class:`~ecgrasp.errors.DetectorError`)
    is raised by :meth:`result` (or the result of :meth:`then`'s future) in the thread that
    asks; an error the run meets first (an unreadable log) is reported first, as before.

    A detector that needs torch (``backend="torch"``, or weights that are not ``.onnx``: the
    ONNX backends export them with torch) is loaded in the caller's thread when first asked
    for, and :meth:`then` runs there too, as before this module: torch's import is seconds of
    Python, which on a second thread slows the log's reading as much (measured: the plan slower
    in 3 of 4 paired runs, by up to 0.6 s, and an unreadable log's error 2.7 s later, the exit
    waiting for the loading).
    """

    def __init__(
        self, weights: str | os.PathLike | None, *, backend: str, num_threads: int | None = None
    ) -> None:
        #: how long the loading took, ms (None until it is done)
        self.load_ms: float | None = None
        self._load_args = (weights, backend, num_threads)
        self._pool: ThreadPoolExecutor | None = None
        self._future: Future[Detector] | None = None
        from ecgrasp.detect.detector import needs_torch

        if needs_torch(weights, backend):
            return
        _import_backend(backend)
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="ecgrasp-detector")
        self._future = self._pool.submit(
            self._load, weights, backend=backend, num_threads=num_threads
        )

    def _load(
        self, weights: str | os.PathLike | None, *, backend: str, num_threads: int | None
    ) -> Detector:
        from ecgrasp.detect.detector import load_detector

        t0 = time.perf_counter()
        try:
            return load_detector(weights, backend=backend, num_threads=num_threads)
        finally:
            self.load_ms = (time.perf_counter() - t0) * 1000

    def result(self) -> Detector:
        """The loaded detector (waits for the loading to end; re-raises its error)."""
        if self._pool is not None:
            self._pool.shutdown(wait=False)  # the thread ends with what it was given
        if self._future is None:  # loaded here, now
            weights, backend, num_threads = self._load_args
            self._future = _done(self._load, weights, backend=backend, num_threads=num_threads)
        return self._future.result()

    def then(self, fn: Callable[..., T], /, *args: Any, **kwargs: Any) -> Future[T]:
        """``fn(detector, *args, **kwargs)`` on the loading thread, once the detector is loaded
        (the last thing the thread runs; here and now for a detector that needs torch)."""
        if self._pool is None:
            return _done(lambda: fn(self.result(), *args, **kwargs))

        def run() -> T:
            return fn(self._future.result(), *args, **kwargs)

        future = self._pool.submit(run)
        self._pool.shutdown(wait=False)
        return future


def _import_backend(backend: str) -> None:
    """Import the detector's modules here, before the thread starts: an import is Python code
    and file look-ups, which on a second thread wait for the GIL at every step while the main
    thread reads the log (measured: onnxruntime's import went from ~35 ms to ~200 ms, and the
    log's reading slowed by as much); the session's build and the model's read release it."""
    import ecgrasp.detect.detector
    import ecgrasp.detect.onnx_export  # noqa: F401

    if backend == "onnxruntime":
        import onnxruntime  # noqa: F401


def _done(fn: Callable[..., T], /, *args: Any, **kwargs: Any) -> Future[T]:
    """A future already holding ``fn(*args, **kwargs)``, or the error it raised."""
    future: Future[T] = Future()
    try:
        future.set_result(fn(*args, **kwargs))
    except Exception as err:  # (raised again by the future's result, where it is asked for)
        future.set_exception(err)
    return future
