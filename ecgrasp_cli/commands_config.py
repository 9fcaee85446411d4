"""``ecgrasp config``: the effective configuration and where each value comes from."""

from __future__ import annotations

from typing import Annotated

import typer

from ecgrasp_cli.config_option import ConfigOpt, load_config_option
from ecgrasp_cli.output import emit_json, say


def register(app: typer.Typer) -> None:
    @app.command(
        "config",
        help=(
            "Print the effective configuration: every parameter of the pipeline with its value "
            "and its source (default, the --config TOML file or stdin, or the command line).\n\n"
            "Example: ecgrasp config --config lab.toml --json\n\n"
            "Example: printf '[place]\\ndt_m = 0.2\\n' | ecgrasp config --config -"
        ),
    )
    def config_cmd(
        config: ConfigOpt = None,
        json_out: Annotated[
            bool, typer.Option("--json", help="Print only JSON on stdout.")
        ] = False,
    ) -> None:
        from ecgrasp.config import build_records

        cfg = load_config_option(config)
        build_records(cfg)  # reject values the stages would reject, now
        if json_out:
            emit_json({"file": cfg.file, "settings": cfg.to_dict()})
            return
        section = None
        for (s, k), (v, src) in cfg.values.items():
            if s != section:
                say(f"[{s}]")
                section = s
            shown = list(v) if isinstance(v, tuple) else v
            say(f"  {k} = {shown!r}    # {src}")
