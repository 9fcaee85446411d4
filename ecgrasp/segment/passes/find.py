"""The interface of the passes that find new objects in the readings no object holds."""

from __future__ import annotations

from typing import ClassVar, Protocol

import numpy as np

from ecgrasp.segment.context import FrameContext


class FindPass(Protocol):
    """A pass that finds objects among the free readings (the frozen ``Params`` of its
    module)."""

    #: the key of its time in ``SegmentResult.timings_ms``
    name: ClassVar[str]

    def run(
        self, objects: np.ndarray, free: np.ndarray, frame: FrameContext
    ) -> tuple[np.ndarray, int]:
        """``objects`` (H, W) int32, every object so far (0 = none); ``free`` (H, W) bool,
        the kept readings none of them holds. Returns the new objects (H, W) int32 (1..n,
        0 = none) and n."""
        ...
