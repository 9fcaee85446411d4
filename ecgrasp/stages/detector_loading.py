"""The detector, loaded on a second thread while the log is read and the table plane fitted.

Loading is most of the detector's cost in a one-scene run (importing onnxruntime, reading and
checking the 18 MB model, building the session: ~0.15 s on the 2-core development box, against
~10 ms for the forward pass), and none of it depends on the frames. onnxruntime builds its
session and runs with the GIL released, so on a machine with a second core that time overlaps
the log's reading and the plane's RANSAC instead of adding to them. The result is the same
detector: loading reads nothing the main thread writes.
"""

from __future__ import annotations

import os
from concurrent.futures import Future, ThreadPoolExecutor
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from ecgrasp.detect.detector import Detector


class DetectorLoading:
    """A detector being loaded on its own thread; :meth:`result` waits for it.

    An error while loading (a missing or corrupt model: :class:`~ecgrasp.errors.DetectorError`)
    is raised by :meth:`result`, in the main thread, where the loading would have raised it;
    an error the run meets first (an unreadable log) is reported first, as before.
    """

    def __init__(
        self, weights: str | os.PathLike | None, *, backend: str, num_threads: int | None = None
    ) -> None:
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="ecgrasp-detector")
        self._future: Future[Detector] = self._pool.submit(
            _load, weights, backend=backend, num_threads=num_threads
        )
        # the thread ends when the loading does: nothing more is ever submitted
        self._pool.shutdown(wait=False)

    def result(self) -> Detector:
        """The loaded detector (waits for the loading to end; re-raises its error)."""
        return self._future.result()


def _load(weights: str | os.PathLike | None, *, backend: str, num_threads: int | None) -> Detector:
    from ecgrasp.detect.detector import load_detector

    return load_detector(weights, backend=backend, num_threads=num_threads)
