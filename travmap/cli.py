"""The ``travmap`` command line (Typer).

User errors (bad config, missing file, bad value) print one line per problem
to stderr, prefixed ``travmap: error:``, and exit with code 2: never a traceback.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console

import travmap
from travmap.config import config_json_schema, config_to_yaml, load_config
from travmap.errors import TravmapError

app = typer.Typer(
    name="travmap",
    help="Traversability mapping for negative-pressure wall-climbing robots.",
    no_args_is_help=True,
    rich_markup_mode="rich",
    pretty_exceptions_enable=False,
    add_completion=False,
)
config_app = typer.Typer(help="Show, check and document configurations.", no_args_is_help=True)
app.add_typer(config_app, name="config")

console = Console()
ConfigArg = Annotated[
    Path | None,
    typer.Argument(help="YAML config file; omitted: the built-in defaults.", show_default=False),
]


def _version_callback(value: bool) -> None:
    if value:
        typer.echo(f"travmap {travmap.__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[
        bool,
        typer.Option(
            "--version", callback=_version_callback, is_eager=True, help="Print the version."
        ),
    ] = False,
) -> None:
    """Traversability mapping for negative-pressure wall-climbing robots."""


@config_app.command("show")
def config_show(config: ConfigArg = None) -> None:
    """Print the effective config (every default filled in) as YAML."""
    typer.echo(config_to_yaml(load_config(config)), nl=False)


@config_app.command("check")
def config_check(config: Annotated[Path, typer.Argument(help="YAML config file.")]) -> None:
    """Validate a config file; exit 0 when it is valid, 2 with every problem listed otherwise."""
    load_config(config)
    typer.echo(f"{config}: valid")


@config_app.command("schema")
def config_schema() -> None:
    """Print the JSON schema of the config."""
    typer.echo(json.dumps(config_json_schema(), indent=2))


@config_app.command("reference")
def config_reference() -> None:
    """Print the config reference (Markdown), generated from the schema."""
    from travmap.config_docs import config_reference_markdown

    typer.echo(config_reference_markdown(), nl=False)


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``travmap`` script."""
    command = typer.main.get_command(app)
    try:
        command.main(args=argv, prog_name="travmap", standalone_mode=True)
    except TravmapError as exc:
        for line in str(exc).splitlines() or ["(no message)"]:
            print(f"travmap: error: {line}", file=sys.stderr)
        return 2
    except SystemExit as exc:
        code = exc.code
        return code if isinstance(code, int) else (0 if code is None else 1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
