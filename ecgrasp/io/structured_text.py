"""Reading YAML and JSON that come from outside: bounded in size, aliases and nesting.

A few hundred bytes of YAML can describe gigabytes: each alias (``*a``) stands for a whole
earlier node, and nested aliases multiply (the "billion laughs"). PyYAML's safe loader shares
the aliased node rather than copying it, but anything that walks or prints the result then
expands it. So the loader here counts aliases and refuses more than ``max_aliases`` (rosbag2's
``metadata.yaml`` and calibration files use none), refuses nesting deeper than ``max_depth``,
and the text is refused beyond ``max_bytes`` before it is parsed. JSON nesting deeper than
Python's recursion limit raises RecursionError in ``json.loads``; it is one clear error here.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from ecgrasp.errors import EcgraspError

MAX_ALIASES = 100
MAX_DEPTH = 64
MAX_BYTES = 16 * 2**20


def read_text_bounded(
    path: Path, *, max_bytes: int = MAX_BYTES, error: type[EcgraspError], what: str
) -> str:
    """The UTF-8 text of ``path``, refused (``error``) when longer than ``max_bytes``."""
    try:
        with path.open("rb") as fh:
            data = fh.read(max_bytes + 1)
    except OSError as err:
        raise error(f"cannot read {what} {path}: {err.strerror or err}") from None
    if len(data) > max_bytes:
        raise error(f"{what} {path} is over {max_bytes // 2**20} MiB; that is no {what}")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as err:
        raise error(f"{what} {path} is not UTF-8 text (byte {err.start})") from None


def load_yaml(
    text: str,
    *,
    error: type[EcgraspError],
    what: str,
    max_aliases: int = MAX_ALIASES,
    max_depth: int = MAX_DEPTH,
) -> Any:
    """``yaml.safe_load(text)`` with at most ``max_aliases`` aliases and ``max_depth`` levels
    of nesting; a YAML error, or either limit, raises ``error`` with one line."""
    import yaml

    class _BoundedLoader(yaml.SafeLoader):
        aliases = 0
        depth = 0

        def compose_node(self, parent: Any, index: Any) -> Any:
            if self.check_event(yaml.AliasEvent):
                self.aliases += 1
                if self.aliases > max_aliases:
                    raise error(
                        f"{what} uses more than {max_aliases} YAML aliases (*name); "
                        "refused, as aliases can expand without bound"
                    )
            self.depth += 1
            try:
                if self.depth > max_depth:
                    raise error(f"{what} nests deeper than {max_depth} levels; refused")
                return super().compose_node(parent, index)
            finally:
                self.depth -= 1

    loader = _BoundedLoader(text)
    try:
        return loader.get_single_data()
    except yaml.YAMLError as err:
        line = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise error(f"{what} is not valid YAML: {line[:200]}") from None
    finally:
        loader.dispose()


def load_json(text: str | bytes, *, error: type[EcgraspError], what: str) -> Any:
    """``json.loads(text)``; invalid JSON or nesting too deep to parse raise ``error``."""
    try:
        return json.loads(text)
    except RecursionError:
        raise error(f"{what} nests too deeply to be read; refused") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise error(f"{what} is not valid JSON: {str(err)[:200]}") from None
