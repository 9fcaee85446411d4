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
            "Print the effective configuration: every parameter of the pipeline with its value, "
            "its source (default, the --config TOML file or stdin, or the command line) and "
            "what it means.\n\n"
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
        from ecgrasp.config import pass_key_of
        from ecgrasp.config_meaning import meaning_of

        if json_out:
            table = cfg.to_dict()
            for s, keys in table.items():
                for k, entry in keys.items():
                    entry["meaning"] = meaning_of(s, k)
            emit_json({"file": cfg.file, "settings": table})
            return
        section = None
        for (s, k), (v, src) in cfg.listing():
            if s != section:
                say(f"[{s}]")
                section = s
            shown = list(v) if isinstance(v, tuple) else v
            alias = pass_key_of(k) if s == "segment" else None
            also = f" (or [segment.{alias[0]}] {alias[1]})" if alias else ""
            say(f"  {k} = {shown!r}    # {src}: {meaning_of(s, k)}{also}")
