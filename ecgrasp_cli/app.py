"""The ``ecgrasp`` Typer application: subcommands are registered here, imported lazily.

Heavy libraries (torch, open3d, rerun) are imported inside the commands that need them, so that
``ecgrasp --help`` stays instant.
"""

from __future__ import annotations

import sys

import typer

from ecgrasp_cli import state

app = typer.Typer(
    name="ecgrasp",
    help=(
        "Plan how a robot arm gets at a target object hemmed in by others, from a recorded "
        "RGB-D log (ROS 2 MCAP or ROS 1 bag).\n\n"
        "Example: ecgrasp place sample_data/experiment3.mcap --target apple"
    ),
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
)


def version_line() -> str:
    """``ecgrasp X.Y.Z``: ``ecgrasp.__version__``, the version the artifacts' provenance records.

    When the installed package's metadata says otherwise (an install older than the source tree),
    both are shown, so that a bug report tells which code ran.
    """
    from importlib.metadata import PackageNotFoundError, version

    from ecgrasp import __version__

    line = f"ecgrasp {__version__}"
    try:
        installed = version("ecgrasp")
    except PackageNotFoundError:  # run from a source tree that was never installed
        return line
    if installed != __version__:
        line += f" (the installed package metadata says {installed}; reinstall: pip install -e .)"
    return line


def _show_version(value: bool) -> None:
    if value:
        sys.stdout.write(version_line() + "\n")
        raise typer.Exit(0)


@app.callback()
def _root(
    debug: bool = typer.Option(
        False, "--debug", help="Show the full traceback of an error instead of one line."
    ),
    _version: bool = typer.Option(
        False,
        "--version",
        "-V",
        callback=_show_version,
        is_eager=True,
        help="Print the ecgrasp version and exit.",
    ),
) -> None:
    state.DEBUG = debug


# Each module ecgrasp_cli/commands_<name>.py defines ``register(app)``; the order here is the order
# of the subcommands in ``ecgrasp --help``.
_COMMAND_MODULES: list[str] = [
    "commands_info",
    "commands_detect",
    "commands_segment",
    "commands_fit",
    "commands_field",
    "commands_place",
    "commands_view",
    "commands_simulate",
    "commands_config",
]


def _register() -> None:
    import importlib

    for name in _COMMAND_MODULES:
        importlib.import_module(f"ecgrasp_cli.{name}").register(app)


_register()


def main() -> None:
    """Console-script entry point: run the app, turn ecgrasp errors into one line and exit 1.

    Usage errors are Click's own (exit 2, with the usage line); anything that is not an
    :class:`~ecgrasp.errors.EcgraspError` is a bug and says so, traceback only under --debug.
    """
    import signal

    from ecgrasp.errors import EcgraspError
    from ecgrasp.io.atomic import MACHINE_FAULTS
    from ecgrasp_cli.output import one_line

    # SIGTERM (kill, timeout, systemd) unwinds like Ctrl-C: the atomic writers remove their
    # temporary files on the way out; exit status 143 as for a default SIGTERM
    signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        app()  # standalone mode: Click prints usage errors and exits 2 by itself
    except EcgraspError as e:
        if state.DEBUG:
            raise
        line = one_line(str(e))
        # bounded: a message that quotes input (a list of topics, a value) stays one screen
        sys.stderr.write(f"error: {line if len(line) <= 2000 else line[:2000] + ' ...'}\n")
        sys.exit(1)
    except OSError as e:
        if state.DEBUG:
            raise
        if e.errno not in MACHINE_FAULTS:
            _unexpected(e)
        # a fault of the machine (permissions, a full or read-only disk), not a bug
        where = f" {one_line(str(e.filename))}" if e.filename is not None else ""
        sys.stderr.write(f"error: cannot use{where}: {e.strerror or e}\n")
        sys.exit(1)
    except Exception as e:
        if state.DEBUG:
            raise
        _unexpected(e)


def _unexpected(e: BaseException) -> None:
    """A bug: one line that says so, then exit 1."""
    from ecgrasp_cli.output import one_line

    sys.stderr.write(
        f"error: unexpected {type(e).__name__}: {one_line(str(e))[:500]} (run with --debug "
        "for the traceback and please report it)\n"
    )
    sys.exit(1)


def _on_sigterm(signum: int, frame: object) -> None:
    import signal

    signal.signal(signal.SIGTERM, signal.SIG_IGN)  # one unwinding is enough
    sys.stderr.write("terminated (SIGTERM): no partial output left\n")
    raise SystemExit(128 + signum)


if __name__ == "__main__":
    main()
