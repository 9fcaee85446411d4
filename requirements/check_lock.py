"""Check that the lock (requirements/lock.txt) agrees with pyproject.toml, or report drift.

    python requirements/check_lock.py            # lock vs pyproject.toml; exit 1 on disagreement
    python requirements/check_lock.py --drift    # installed packages vs the lock (make test-latest)

The lock is written by pip-compile (``make lock``). It agrees with the project when every
requirement that ``pyproject.toml`` declares (dependencies, the ``dev`` and ``ray`` extras, the
build system) and every line of ``requirements/tools.in`` is pinned there, at a version the
requirement allows, with hashes; and when every pin the lock says comes from ``pyproject.toml``
is still declared there. Run with the project's virtualenv (it needs ``packaging``).
"""

from __future__ import annotations

import argparse
import re
import sys
import tomllib
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

from packaging.markers import default_environment
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name
from packaging.version import Version

ROOT = Path(__file__).resolve().parents[1]
LOCK = ROOT / "requirements" / "lock.txt"
TOOLS = ROOT / "requirements" / "tools.in"
PYPROJECT = ROOT / "pyproject.toml"
#: The extras that `make setup` installs (and so the lock must cover).
EXTRAS = ("dev", "ray")

_PIN = re.compile(r"^([A-Za-z0-9][A-Za-z0-9._-]*)==([^\s\\;]+)")
_VIA_PYPROJECT = "(pyproject.toml)"


@dataclass
class Pin:
    """One ``name==version`` entry of the lock, its hashes and its ``# via`` sources."""

    version: str
    hashes: int = 0
    via: list[str] = field(default_factory=list)


def parse_lock(text: str) -> dict[str, Pin]:
    """Pins of a pip-compile lock, by canonical name."""
    pins: dict[str, Pin] = {}
    current: Pin | None = None
    in_via = False
    for raw in text.splitlines():
        line = raw.strip()
        m = _PIN.match(raw)
        if m:
            current = Pin(version=m[2])
            pins[canonicalize_name(m[1])] = current
            in_via = False
        elif current is not None and line.startswith("--hash="):
            current.hashes += 1
        elif current is not None and line.startswith("# via"):
            in_via = True
            rest = line[len("# via") :].strip()
            if rest:
                current.via.append(rest)
        elif current is not None and in_via and line.startswith("#   "):
            current.via.append(line[1:].strip())
        elif not line:
            in_via = False
    return pins


def declared_requirements(pyproject: Mapping, tools_lines: Iterable[str]) -> list[Requirement]:
    """Every requirement the lock must satisfy: runtime, the extras, build system, tools."""
    project = pyproject["project"]
    texts = list(project.get("dependencies", []))
    for extra in EXTRAS:
        texts += project.get("optional-dependencies", {}).get(extra, [])
    texts += pyproject.get("build-system", {}).get("requires", [])
    for line in tools_lines:
        line = line.split("#", 1)[0].strip()
        if line:
            texts.append(line)
    return [Requirement(t) for t in texts]


def lock_problems(
    pins: Mapping[str, Pin], requirements: Iterable[Requirement], *, direct: Iterable[str] = ()
) -> list[str]:
    """What is wrong between the lock's pins and the declared requirements (empty: agree).

    ``direct`` are the canonical names that ``pyproject.toml`` declares; a pin that the lock
    says comes from ``pyproject.toml`` but is not among them is stale.
    """
    env = default_environment()
    problems = []
    for req in requirements:
        if req.marker is not None and not req.marker.evaluate(env):
            continue
        name = canonicalize_name(req.name)
        pin = pins.get(name)
        if pin is None:
            problems.append(f"{req} is declared but not in the lock")
            continue
        # a local version (2.13.0+cpu) satisfies ==2.13.0, as pip has it
        if not req.specifier.contains(Version(pin.version), prereleases=True):
            problems.append(f"{req} is declared but the lock pins {req.name}=={pin.version}")
    direct_names = set(direct)
    for name, pin in pins.items():
        if pin.hashes == 0:
            problems.append(f"{name}=={pin.version} has no hash in the lock")
        from_pyproject = any(_VIA_PYPROJECT in v for v in pin.via)
        if direct_names and from_pyproject and name not in direct_names:
            problems.append(
                f"{name} is locked as a dependency of pyproject.toml, which no longer declares it"
            )
    return problems


def drift(pins: Mapping[str, Pin], installed: Mapping[str, str]) -> list[str]:
    """Installed packages whose version differs from the lock's (``name lock -> installed``)."""
    out = []
    for name, version in sorted(installed.items()):
        pin = pins.get(name)
        if pin is None:
            out.append(f"{name}: not in the lock -> {version}")
        elif Version(pin.version) != Version(version):
            out.append(f"{name}: {pin.version} -> {version}")
    return out


def _installed() -> dict[str, str]:
    from importlib import metadata

    found = {}
    for dist in metadata.distributions():
        name = canonicalize_name(dist.metadata["Name"])
        if name != "ecgrasp":
            found[name] = dist.version
    return found


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--drift", action="store_true", help="installed packages vs the lock")
    args = parser.parse_args(argv)
    pins = parse_lock(LOCK.read_text())
    if args.drift:
        lines = drift(pins, _installed())
        print(f"{len(lines)} package(s) differ from {LOCK.relative_to(ROOT)}:")
        for line in lines:
            print(f"  {line}")
        return 0
    pyproject = tomllib.loads(PYPROJECT.read_text())
    reqs = declared_requirements(pyproject, TOOLS.read_text().splitlines())
    project_reqs = declared_requirements(pyproject, [])
    problems = lock_problems(pins, reqs, direct={canonicalize_name(r.name) for r in project_reqs})
    for p in problems:
        print(f"lock: {p}", file=sys.stderr)
    if problems:
        print(
            "lock: requirements/lock.txt disagrees with pyproject.toml: run `make lock`",
            file=sys.stderr,
        )
        return 1
    print(f"lock: {len(pins)} pins agree with pyproject.toml and requirements/tools.in")
    return 0


if __name__ == "__main__":
    sys.exit(main())
