"""The interface of the passes that reject clusters: each looks at the clusters still kept and
drops those that are no objects, each with its reason; and the clusters as they read them."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar, Protocol

import numpy as np

from ecgrasp.camera import seen_area_m2
from ecgrasp.segment.context import FrameContext


@dataclass
class Clusters:
    """The clusters 1..n of one label image and what the reject passes read of them, each
    derived product computed once, when a pass first asks for it.

    Attributes
    ----------
    labels : ndarray, (H, W) int32
        0 = none, k = cluster k (1..n).
    n : int
    frame : FrameContext
        The frame they are in.
    """

    labels: np.ndarray
    n: int
    frame: FrameContext
    _cache: dict = field(default_factory=dict, repr=False)

    def _once(self, key: str, make):
        if key not in self._cache:
            self._cache[key] = make()
        return self._cache[key]

    @property
    def selected(self) -> np.ndarray:
        """(H, W) bool: the pixels of some cluster."""
        return self._once("selected", lambda: self.labels > 0)

    @property
    def ids(self) -> np.ndarray:
        """(M,) int32: the cluster of each selected pixel (row-major order)."""
        return self._once("ids", lambda: self.labels[self.selected])

    @property
    def pixels(self) -> tuple[np.ndarray, np.ndarray]:
        """(flat indices (M,) int64, ascending; their clusters (M,) int32): every cluster
        pixel."""
        return self._once("flat", lambda: np.flatnonzero(self.selected)), self.ids

    @property
    def heights_m(self) -> np.ndarray:
        """(M,) float32: each selected pixel's height above the table, metres."""
        return self._once("heights", lambda: self.frame.points_table_m[..., 2][self.selected])

    @property
    def counts(self) -> np.ndarray:
        """(n + 1,) int64: each cluster's pixel count (entry 0 unused)."""
        return self._once("counts", lambda: np.bincount(self.ids, minlength=self.n + 1))

    @property
    def seen_area_m2(self) -> np.ndarray:
        """(n + 1,) float64: each cluster's seen area, m^2 (entry 0 unused).

        Each pixel covers (z/fx)(z/fy) of a surface facing the camera."""

        def area() -> np.ndarray:
            K = self.frame.intrinsics
            z = self.frame.depth_m[self.selected]
            return np.bincount(self.ids, weights=seen_area_m2(z, K.fx, K.fy), minlength=self.n + 1)

        return self._once("area", area)

    def count_at_least(self, height_m: float) -> np.ndarray:
        """(n + 1,) int64: each cluster's pixels at least ``height_m`` above the table."""
        return np.bincount(self.ids[self.heights_m >= height_m], minlength=self.n + 1)

    def pixels_of(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """(rows, cols) of cluster ``k``'s pixels, each (m,) int64."""
        rows, cols = self._once("pixels", lambda: np.nonzero(self.selected))
        mine = self.ids == k
        return rows[mine], cols[mine]


class RejectPass(Protocol):
    """A pass that drops clusters that are no objects (the frozen ``Params`` of its module)."""

    #: the key of its time in ``SegmentResult.timings_ms``
    name: ClassVar[str]

    def run(self, clusters: Clusters, ok: np.ndarray) -> dict[int, str]:
        """``clusters``: the clusters 1..n as the pass's group reads them (:class:`Clusters`
        for the size filter, ``feet.FootClusters`` for the board's rules); ``ok`` (n,) bool:
        the clusters still kept (cluster k at ``ok[k - 1]``).
        Returns the clusters it drops among them: {k: the reason}."""
        ...
