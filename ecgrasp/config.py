"""Every tunable parameter of the pipeline in one place, with its default, type and source.

Defaults live in the parameter records of the stages themselves (``SegmentParams``,
``PlannerParams``, ``FieldParams``) and in the small records below (reader, detect, fit,
pipeline); this module enumerates them as *settings* ``section.key``, reads a TOML file
(``--config FILE``) and merges command-line overrides on top:

    command line  >  configuration file  >  built-in default

Each effective value remembers where it came from (``ecgrasp config`` prints that).
"""

from __future__ import annotations

import dataclasses
import os
import tomllib
import types
import typing
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ecgrasp.errors import ConfigError
from ecgrasp.field.potential import FieldParams
from ecgrasp.place.planner import PlannerParams
from ecgrasp.segment.segmenter import SegmentParams


@dataclass(frozen=True)
class ReaderParams:
    """How logs are read (topics, extrinsics); ``None`` = auto-detect / none."""

    color_topic: str | None = None
    depth_topic: str | None = None
    info_topic: str | None = None
    extrinsics: str | None = None


@dataclass(frozen=True)
class DetectParams:
    """The detector stage's options."""

    score: float = 0.4
    classes: str | None = None
    # comma-separated class names dropped from the detections: a "dining table" or "bench" box
    # covers the whole table and would swallow the points of every untrained object on it
    exclude: str = "dining table,bench"
    roi: str = "table"
    backend: str = "torch"
    weights: str | None = None


@dataclass(frozen=True)
class FitParams:
    """Footprint rectangle: 'pca' (the paper's, along the major axis) or 'min-area'."""

    rect: str = "pca"


@dataclass(frozen=True)
class PipelineParams:
    """End-to-end options of ``ecgrasp place LOG``."""

    target: str | None = None
    fuse: int = 5
    seed: int = 0


#: section name -> parameter record type. ``place.field`` is PlannerParams' nested FieldParams.
SECTIONS: dict[str, type] = {
    "reader": ReaderParams,
    "detect": DetectParams,
    "segment": SegmentParams,
    "fit": FitParams,
    "field": FieldParams,
    "place": PlannerParams,
    "pipeline": PipelineParams,
}


@dataclass(frozen=True)
class Setting:
    """One parameter: ``section.key``, its default and its Python type annotation."""

    section: str
    key: str
    default: Any
    annotation: Any


def settings() -> list[Setting]:
    """All settings, in section order then field order (nested records are their own section)."""
    out = []
    for section, cls in SECTIONS.items():
        hints = typing.get_type_hints(cls)
        for f in dataclasses.fields(cls):
            if dataclasses.is_dataclass(hints[f.name]):
                continue  # PlannerParams.field is the [field] section
            default = f.default if f.default is not dataclasses.MISSING else f.default_factory()
            out.append(Setting(section, f.name, default, hints[f.name]))
    return out


def _coerce(value: Any, annotation: Any, where: str) -> Any:
    """Check a TOML value against a field annotation (int/float/str/bool/tuple/None unions)."""
    origin = typing.get_origin(annotation)
    args = typing.get_args(annotation)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        errors = []
        for a in args:
            if a is type(None):
                continue
            try:
                return _coerce(value, a, where)
            except ConfigError as e:
                errors.append(str(e))
        raise ConfigError(errors[0] if errors else f"{where}: invalid value {value!r}")
    if origin is tuple:
        if not isinstance(value, list | tuple):
            raise ConfigError(f"{where} must be a list of {len(args)} numbers, got {value!r}")
        n = len(args) if args and args[-1] is not Ellipsis else len(value)
        if len(value) != n:
            raise ConfigError(f"{where} must have {n} values, got {len(value)}")
        return tuple(_coerce(v, args[0], where) for v in value)
    if annotation is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{where} must be true or false, got {value!r}")
        return value
    if annotation is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{where} must be an integer, got {value!r}")
        return value
    if annotation is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(f"{where} must be a number, got {value!r}")
        return float(value)
    if annotation is str:
        if not isinstance(value, str):
            raise ConfigError(f"{where} must be a string, got {value!r}")
        return value
    raise ConfigError(f"{where}: unsupported setting type {annotation!r}")


@dataclass
class Config:
    """Effective configuration: ``values[(section, key)] = (value, source)``."""

    values: dict[tuple[str, str], tuple[Any, str]]
    file: str | None = None

    def get(self, section: str, key: str) -> Any:
        return self.values[(section, key)][0]

    def source(self, section: str, key: str) -> str:
        return self.values[(section, key)][1]

    def section(self, section: str) -> dict[str, Any]:
        return {k: v for (s, k), (v, _) in self.values.items() if s == section}

    def with_overrides(self, section: str, **overrides: Any) -> Config:
        """A copy where the non-``None`` ``overrides`` of ``section`` come from the command line."""
        values = dict(self.values)
        for key, v in overrides.items():
            if v is None:
                continue
            if (section, key) not in values:
                raise KeyError(f"no setting {section}.{key}")
            values[(section, key)] = (v, "command line")
        return Config(values=values, file=self.file)

    # records for the stages ------------------------------------------------------------------

    def reader(self) -> ReaderParams:
        return ReaderParams(**self.section("reader"))

    def detect(self) -> DetectParams:
        return DetectParams(**self.section("detect"))

    def segment(self) -> SegmentParams:
        return SegmentParams(**self.section("segment"))

    def fit(self) -> FitParams:
        return FitParams(**self.section("fit"))

    def field_params(self) -> FieldParams:
        return FieldParams(**self.section("field"))

    def planner(self) -> PlannerParams:
        return PlannerParams(**self.section("place"), field=self.field_params())

    def pipeline(self) -> PipelineParams:
        return PipelineParams(**self.section("pipeline"))

    def to_dict(self) -> dict[str, dict[str, dict[str, Any]]]:
        out: dict[str, dict[str, dict[str, Any]]] = {}
        for (s, k), (v, src) in self.values.items():
            out.setdefault(s, {})[k] = {
                "value": list(v) if isinstance(v, tuple) else v,
                "source": src,
            }
        return out


def load_config(path: str | os.PathLike | None = None) -> Config:
    """Defaults, overlaid with the TOML file at ``path`` (if given).

    Raises :class:`ConfigError` for a missing or unparsable file, an unknown section or key
    (naming the valid ones) or a value of the wrong type. Values are validated again when the
    stage records are built (e.g. ``dt_m`` must be > 0).
    """
    values = {(s.section, s.key): (s.default, "default") for s in settings()}
    if path is None:
        return Config(values=values)
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"configuration file {p} does not exist")
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as err:
        raise ConfigError(f"configuration file {p} is not valid TOML: {err}") from err
    annotations = {(s.section, s.key): s.annotation for s in settings()}
    for section, table in data.items():
        if section not in SECTIONS:
            raise ConfigError(
                f"{p}: unknown section [{section}]; sections are {', '.join(SECTIONS)}"
            )
        if not isinstance(table, dict):
            raise ConfigError(f"{p}: [{section}] must be a table of key = value lines")
        for key, raw in table.items():
            if (section, key) not in annotations:
                keys = ", ".join(k for (s, k) in annotations if s == section)
                raise ConfigError(f"{p}: unknown setting {section}.{key}; [{section}] has {keys}")
            value = _coerce(raw, annotations[(section, key)], f"{p}: {section}.{key}")
            values[(section, key)] = (value, f"file {p}")
    return Config(values=values, file=str(p))


def build_records(config: Config) -> dict[str, Any]:
    """All stage records of ``config``; a value rejected by a record raises ConfigError."""
    try:
        return {
            "reader": config.reader(),
            "detect": config.detect(),
            "segment": config.segment(),
            "fit": config.fit(),
            "place": config.planner(),
            "pipeline": config.pipeline(),
        }
    except (ValueError, TypeError) as err:
        raise ConfigError(f"invalid configuration: {err}") from err
