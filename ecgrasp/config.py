"""Every tunable parameter of the pipeline in one place, with its default, type and source.

Defaults live in the parameter records of the stages themselves (``SegmentParams``,
``PlannerParams``, ``FieldParams``) and in the small records below (reader, detect, fit,
pipeline); this module enumerates them as *settings* ``section.key``, reads a TOML file
(``--config FILE``; ``-`` is standard input, read by the CLI and passed here as text) and merges
command-line overrides on top:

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
from ecgrasp.place.gripper import GripperParams
from ecgrasp.place.planner import PlannerParams
from ecgrasp.segment.params import SegmentParams


@dataclass(frozen=True)
class ReaderParams:
    """How logs are read (topics, extrinsics); ``None`` = auto-detect / none."""

    color_topic: str | None = None
    depth_topic: str | None = None
    info_topic: str | None = None
    extrinsics: str | None = None
    # per-image budget, pixels (Azure Kinect colour 4096 x 3072 with 7 % to spare; a plan on
    # a frame this size peaks at about 1.35 GB): a log over it is refused from its headers
    max_image_pixels: int = 13_500_000


@dataclass(frozen=True)
class DetectParams:
    """The detector stage's options."""

    score: float = 0.4
    classes: str | None = None
    # comma-separated class names dropped from the detections: a "dining table" or "bench" box
    # covers the whole table and would swallow the points of every untrained object on it
    exclude: str = "dining table,bench"
    roi: str = "table"
    backend: str = "onnxruntime"  # the shipped ONNX model: no torch at run time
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
    # total memory a batch's workers may take, GB (None: 80 % of this machine's memory); with
    # each worker's peak bounded by [reader] max_image_pixels, --jobs is lowered to fit
    memory_budget_gb: float | None = None


#: section name -> parameter record type. ``field`` and ``gripper`` are PlannerParams' nested
#: FieldParams and GripperParams.
SECTIONS: dict[str, type] = {
    "reader": ReaderParams,
    "detect": DetectParams,
    "segment": SegmentParams,
    "fit": FitParams,
    "field": FieldParams,
    "gripper": GripperParams,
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


def settings(*, passes: bool = False) -> list[Setting]:
    """All settings, in section order then field order (nested records are their own section);
    with ``passes``, after ``[segment]``, every segmentation pass's own thresholds as sections
    ``segment.<pass>`` (:mod:`ecgrasp.segment.pass_knobs`: it imports every pass, so they are
    looked at only where a configuration sets one or ``ecgrasp config`` lists them)."""
    out = []
    for section, cls in SECTIONS.items():
        hints = typing.get_type_hints(cls)
        for f in dataclasses.fields(cls):
            if dataclasses.is_dataclass(hints[f.name]) or (section, f.name) in _NOT_SETTINGS:
                continue  # PlannerParams.field / .gripper are the [field] / [gripper] sections
            default = f.default if f.default is not dataclasses.MISSING else f.default_factory()
            out.append(Setting(section, f.name, default, hints[f.name]))
        if section == "segment" and passes:
            out += [
                Setting(f"segment.{k.table}", k.key, k.default, k.annotation) for k in _pass_knobs()
            ]
    return out


#: fields of the stage records that are no settings of their own: SegmentParams.tuning carries
#: the ``[segment.<pass>]`` thresholds, which are settings one by one
_NOT_SETTINGS = {("segment", "tuning")}


def _pass_knobs() -> tuple:
    from ecgrasp.segment.pass_knobs import knobs

    return knobs()


def _passes_without_thresholds() -> set[str]:
    from ecgrasp.segment.pass_knobs import pass_names

    return set(pass_names()) - {k.table for k in _pass_knobs()}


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
    """Effective configuration: ``values[(section, key)] = (value, source)``.

    ``file`` is the configuration file's path, ``"-"`` when it came from standard input, None
    without one.
    """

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
        # the passes' own thresholds that are not at their defaults (SegmentParams.tuning)
        tuning = tuple(
            (s.removeprefix("segment."), k, v)
            for (s, k), (v, src) in self.values.items()
            if s.startswith("segment.") and src != "default"
        )
        return SegmentParams(**self.section("segment"), tuning=tuning)

    def fit(self) -> FitParams:
        return FitParams(**self.section("fit"))

    def field_params(self) -> FieldParams:
        return FieldParams(**self.section("field"))

    def gripper(self) -> GripperParams:
        return GripperParams(**self.section("gripper"))

    def planner(self) -> PlannerParams:
        return PlannerParams(
            **self.section("place"), field=self.field_params(), gripper=self.gripper()
        )

    def pipeline(self) -> PipelineParams:
        return PipelineParams(**self.section("pipeline"))

    def listing(self) -> list[tuple[tuple[str, str], tuple[Any, str]]]:
        """Every setting with its (value, source), in :func:`settings` order, the passes' own
        thresholds included (those the configuration does not set at their defaults)."""
        return [
            ((s.section, s.key), self.values.get((s.section, s.key), (s.default, "default")))
            for s in settings(passes=True)
        ]

    def to_dict(self) -> dict[str, dict[str, dict[str, Any]]]:
        """:meth:`listing` as ``{section: {key: {"value", "source"}}}``."""
        out: dict[str, dict[str, dict[str, Any]]] = {}
        for (s, k), (v, src) in self.listing():
            out.setdefault(s, {})[k] = {
                "value": list(v) if isinstance(v, tuple) else v,
                "source": src,
            }
        return out


#: Settings renamed since they were first read: old (section, key) -> new (section, key).
RENAMED: dict[tuple[str, str], tuple[str, str]] = {
    ("place", "gripper_max_width_m"): ("gripper", "max_opening_m"),
}

#: ``[segment.<pass>]`` tables: the settings of one segmentation pass under its own name, e.g.
#: ``[segment.touching]`` ``min_part_area_m2 = 0.002`` is ``[segment]``
#: ``split_touching_area_m2 = 0.002`` (the flat keys still read; a setting given both ways is
#: refused). pass -> {key in its table: the flat ``[segment]`` key}.
PASS_TABLES: dict[str, dict[str, str]] = {
    "merge_overlapping": {"min_overlap": "merge_overlap"},
    "split_bridged": {"min_gap_m": "split_bridged_gap_m"},
    "merge_rims": {"enabled": "merge_rims"},
    "merge_fragments": {
        "max_area_m2": "merge_fragments_area_m2",
        "spacing_share": "merge_fragments_spacing_share",
        "near_gap_m": "merge_fragments_near_gap_m",
    },
    "merge_occluded": {"max_seen_through": "merge_occluded_max_seen"},
    "touching": {"min_part_area_m2": "split_touching_area_m2"},
    "stacked": {"min_face_area_m2": "split_stacked_face_m2"},
    "sparse": {"cell_m": "sparse_cell_m"},
    "dark": {"max_luma_ratio": "dark_max_luma_ratio"},
    "coloured": {"min_hue_deg": "coloured_min_hue_deg"},
    "flat": {"min_area_m2": "flat_min_area_m2", "peel_outside_m": "flat_peel_m"},
    "naming": {"min_iou": "name_min_iou", "min_inside": "name_min_inside"},
    "board": {
        "reject": "board_reject",
        "max_foot_m": "board_max_foot_m",
        "beyond_m": "board_beyond_m",
        "rim_top_m": "board_rim_top_m",
        "clearance_m": "board_clearance_m",
    },
}


def pass_key_of(key: str) -> tuple[str, str] | None:
    """``(pass, key in its table)`` of a flat ``[segment]`` key, when a pass table holds it."""
    for name, table in PASS_TABLES.items():
        for sub, flat in table.items():
            if flat == key:
                return name, sub
    return None


def _flatten_pass_tables(
    table: dict[str, Any], where: str
) -> tuple[dict[str, Any], dict[str, dict[str, Any]]]:
    """The ``[segment]`` table with its ``[segment.<pass>]`` sub-tables: (the flat keys, with
    the sub-tables' spellings of them; the passes' own thresholds, by section
    ``segment.<pass>``)."""
    out = {k: v for k, v in table.items() if not isinstance(v, dict)}
    own: dict[str, dict[str, Any]] = {}
    knob_keys: dict[str, list[str]] = {}
    for name, sub in table.items():
        if not isinstance(sub, dict):
            continue
        if not knob_keys and (name not in PASS_TABLES or set(sub) - set(PASS_TABLES[name])):
            for k in _pass_knobs():  # (a pass's own threshold: only now are the passes read)
                knob_keys.setdefault(k.table, []).append(k.key)
        tables = [*PASS_TABLES, *(t for t in knob_keys if t not in PASS_TABLES)]
        if name not in tables and name in _passes_without_thresholds():
            raise ConfigError(
                f"{where}: [segment.{name}] has no thresholds of its own: the [segment] keys set "
                "it (ecgrasp config lists them)"
            )
        if name not in tables:
            raise ConfigError(
                f"{where}: unknown table [segment.{name}]; the passes' tables are "
                f"{', '.join(tables)}"
            )
        for key, raw in sub.items():
            flat = PASS_TABLES.get(name, {}).get(key)
            if flat is None and key in knob_keys.get(name, ()):
                own.setdefault(f"segment.{name}", {})[key] = raw
                continue
            if flat is None:
                has = [*PASS_TABLES.get(name, {}), *knob_keys.get(name, ())]
                raise ConfigError(
                    f"{where}: unknown setting segment.{name}.{key}; [segment.{name}] has "
                    f"{', '.join(has)}"
                )
            if flat in out:
                raise ConfigError(
                    f"{where}: segment.{name}.{key} and segment.{flat} are one setting; "
                    "give it once"
                )
            out[flat] = raw
    return out, own


#: ``--config -``: the configuration's TOML text comes from standard input.
STDIN = "-"
#: Largest configuration read, bytes (ours are a few kB; a stream is not read past this)
MAX_CONFIG_BYTES = 2**20


def read_config_bytes(path: str | os.PathLike) -> bytes:
    """The content of the configuration file at ``path``, read once.

    ``path`` may be a regular file or a stream such as a process substitution ``<(...)``
    (``/dev/fd/63``) or a named pipe. A stream cannot be read twice: where the configuration is
    needed again (batch workers), pass this content on (``load_config(text=..., name=...)``)
    rather than the path. Raises :class:`ConfigError` for a missing path, a directory or a file
    that cannot be read.
    """
    p = Path(path)
    if p.is_dir():
        raise ConfigError(f"configuration file {p} is a directory; give a TOML file")
    try:
        with p.open("rb") as fh:  # a stream (/dev/zero, an endless pipe) is read no further
            data = fh.read(MAX_CONFIG_BYTES + 1)
        if len(data) > MAX_CONFIG_BYTES:
            raise ConfigError(
                f"configuration file {p} is over {MAX_CONFIG_BYTES >> 20} MiB; that is no "
                "configuration"
            )
        return data
    except FileNotFoundError:
        raise ConfigError(f"configuration file {p} does not exist") from None
    except OSError as err:
        raise ConfigError(f"cannot read configuration file {p}: {err.strerror or err}") from err


def load_config(
    path: str | os.PathLike | None = None,
    *,
    text: str | bytes | None = None,
    name: str | None = None,
) -> Config:
    """Defaults, overlaid with a TOML configuration (if given).

    Parameters
    ----------
    path : path-like, optional
        The TOML file to read: a regular file, or a stream such as a process substitution
        (``/dev/fd/63``), read once (:func:`read_config_bytes`).
    text : str or bytes, optional
        The TOML content itself, already read (bytes are decoded as UTF-8): what ``--config -``
        read from standard input, or what a parent process read for its workers. Not with
        ``path``.
    name : str, optional
        Where ``text`` came from: its file's path, or ``"-"`` (:data:`STDIN`) for standard
        input. It names the configuration in error messages and in every value's source
        (``file PATH``, or ``stdin``), so that text read once from a file gives the same
        :class:`Config` as the file. Default: ``path``, else ``"-"``.

    Raises :class:`ConfigError` for a missing or unparsable file, an unknown section or key
    (naming the valid ones) or a value of the wrong type. Values are validated again when the
    stage records are built (e.g. ``dt_m`` must be > 0).
    """
    values = {(s.section, s.key): (s.default, "default") for s in settings()}
    if path is not None and text is not None:
        raise ValueError("load_config takes a path or a text, not both")
    if path is None and text is None:
        return Config(values=values)
    if path is not None:
        text = read_config_bytes(path)
        name = str(path) if name is None else name
    name = STDIN if name is None else name
    stdin = name == STDIN
    where = "stdin" if stdin else name
    source = "stdin" if stdin else f"file {name}"
    try:
        if isinstance(text, bytes):
            text = text.decode("utf-8")
        data = tomllib.loads(text)
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as err:
        what = "the configuration on stdin" if stdin else f"configuration file {name}"
        raise ConfigError(f"{what} is not valid TOML: {err}") from err
    annotations = {(s.section, s.key): s.annotation for s in settings()}

    for old, new in RENAMED.items():
        # a setting's old name still reads, as the new one (unless that is given as well)
        table = data.get(old[0])
        if isinstance(table, dict) and old[1] in table:
            raw = table.pop(old[1])
            data.setdefault(new[0], {}).setdefault(new[1], raw)
    for section in data:
        if section.startswith("segment."):
            raise ConfigError(
                f'{where}: section ["{section}"]: write it [{section}], without quotes '
                f"(a table of [segment])"
            )
    if isinstance(data.get("segment"), dict):
        data["segment"], own = _flatten_pass_tables(data["segment"], where)
        if own:
            data.update(own)
            annotations.update({(s.section, s.key): s.annotation for s in settings(passes=True)})
    for section, table in data.items():
        if section not in SECTIONS and not section.startswith("segment."):
            raise ConfigError(
                f"{where}: unknown section [{section}]; sections are {', '.join(SECTIONS)}"
            )
        if not isinstance(table, dict):
            raise ConfigError(f"{where}: [{section}] must be a table of key = value lines")
        for key, raw in table.items():
            if (section, key) not in annotations:
                keys = ", ".join(k for (s, k) in annotations if s == section)
                tables = (
                    [k.table for k in _pass_knobs() if k.key == key] if section == "segment" else []
                )
                if tables:
                    raise ConfigError(
                        f"{where}: segment.{key} is a pass's own threshold: write it under "
                        + " or ".join(f"[segment.{t}]" for t in tables)
                    )
                raise ConfigError(
                    f"{where}: unknown setting {section}.{key}; [{section}] has {keys}"
                )
            value = _coerce(raw, annotations[(section, key)], f"{where}: {section}.{key}")
            values[(section, key)] = (value, source)
    return Config(values=values, file=name)


def build_records(config: Config) -> dict[str, Any]:
    """All stage records of ``config``; a value rejected by a record raises ConfigError."""
    try:  # (SegmentParams checks the passes' own thresholds it carries)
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
