"""Read a .rrd back with Rerun's own reader (``rerun.chunk.RrdReader``) for the viz tests."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any


@dataclass
class Row:
    """One logged row of one entity: its timelines and its components (``Archetype:field``)."""

    static: bool
    times: dict[str, Any]
    components: dict[str, Any] = field(default_factory=dict)


def _values(col: Any) -> list:
    """Python values of an arrow column; timestamps as integer nanoseconds."""
    import pyarrow as pa

    if pa.types.is_timestamp(col.type) or pa.types.is_duration(col.type):
        col = col.cast(pa.int64())
    return col.to_pylist()


class Recording:
    """Every row of every entity of the first recording store of a .rrd file."""

    def __init__(self, path: str | Path) -> None:
        from rerun.chunk import RrdReader

        reader = RrdReader(path)
        self.recordings = reader.recordings()
        self.blueprints = reader.blueprints()
        self.rows: dict[str, list[Row]] = {}
        for chunk in reader.stream().to_chunks():
            ent = chunk.entity_path.lstrip("/")
            rb = chunk.to_record_batch()
            names = rb.schema.names
            timelines = [n for n in names if n in chunk.timeline_names]
            comps = [n for n in names if ":" in n]
            cols = {n: _values(rb.column(n)) for n in timelines + comps}
            for i in range(rb.num_rows):
                row = Row(static=chunk.is_static, times={t: cols[t][i] for t in timelines})
                for c in comps:
                    if cols[c][i] is not None:
                        row.components[c] = cols[c][i]
                self.rows.setdefault(ent, []).append(row)

    @property
    def entities(self) -> set[str]:
        return set(self.rows)

    def at_frame(self, entity: str, component: str, frame: int) -> Any:
        """The component's value logged at ``frame`` (or statically); KeyError if none."""
        for row in self.rows.get(entity, []):
            if component in row.components and (row.static or row.times.get("frame") == frame):
                return row.components[component]
        raise KeyError(f"{entity} has no {component} at frame {frame}")

    def frames_of(self, entity: str, component: str) -> list[int]:
        """The frames at which ``entity`` logged ``component``."""
        return sorted(
            r.times["frame"]
            for r in self.rows.get(entity, [])
            if component in r.components and "frame" in r.times
        )
