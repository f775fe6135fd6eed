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


@app.command("run")
def run(
    config: Annotated[Path, typer.Argument(help="YAML config of the mission.")],
    quiet: Annotated[
        bool, typer.Option("--quiet", "-q", help="Print only the output folder.")
    ] = False,
    as_json: Annotated[bool, typer.Option("--json", help="Print the report as JSON.")] = False,
) -> None:
    """Run the configured mission and write its outputs under [bold]session.output_dir/run_name[/bold].

    [yellow]Today this is the ground-truth survey[/yellow]: the live mapping pipeline (stereo,
    elevation map, learned prediction, tracker) is not built yet. The survey generates or loads
    the wall, evaluates the seal/chamber/pump model at every pose along the waypoints (true S_A,
    drop-offs and their causes) and the 13 ring features on the true surface.
    """
    from travmap.survey import run_survey, write_survey

    cfg = load_config(config)
    out_dir = Path(cfg.session.output_dir) / cfg.session.run_name
    if not quiet and not as_json:
        console.print(
            "[yellow]note:[/yellow] the live mapping session is not built yet; running the "
            "ground-truth survey of the mission instead."
        )
    with console.status(
        "generating the wall and evaluating the adhesion physics ...", spinner="dots"
    ) as status:
        if quiet or as_json:
            status.stop()
        result = run_survey(cfg)
        written = write_survey(result, cfg, out_dir)
    report = json.loads((out_dir / "survey.json").read_text())
    if as_json:
        typer.echo(json.dumps(report, indent=2))
        return
    if quiet:
        typer.echo(str(out_dir))
        return
    from rich.table import Table

    table = Table(title=f"ground-truth survey: {cfg.session.run_name}", show_header=False)
    table.add_row(
        "wall",
        f"{report['wall']['family']} {report['wall']['roughness_class']}, seed {report['wall']['seed']}",
    )
    table.add_row("path", f"{report['path_length_m']:.2f} m, {report['poses']} poses")
    table.add_row(
        "true S_A", "min {min:.2f} / median {median:.2f} / max {max:.2f}".format(**report["s_a"])
    )
    table.add_row("classes", ", ".join(f"{k} {v}" for k, v in report["classes"].items()))
    causes = ", ".join(f"{k} {v}" for k, v in report["drop_off_causes"].items()) or "none"
    table.add_row("drop-offs", f"{report['drop_offs']} ({causes})")
    table.add_row("time", ", ".join(f"{k} {v:.1f} s" for k, v in report["timings_s"].items()))
    console.print(table)
    for path in written:
        console.print(f"wrote {path}")


@app.command("simulate")
def simulate(
    config: Annotated[Path, typer.Argument(help="YAML config of the mission.")],
    out: Annotated[Path, typer.Option("--out", "-o", help="The MCAP log to write.")],
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress bar.")] = False,
    as_json: Annotated[bool, typer.Option("--json", help="Print the summary as JSON.")] = False,
) -> None:
    """Simulate the configured mission in pybullet and record it to an MCAP log (opens in Foxglove).

    The log holds the depth (and, with sim.record_stereo, left/right) images, camera
    calibration, the TF tree, odometry, inclinometer, georeference fixes, on-board adhesion
    measurements, the true pose and the true adhesion state, and any drop-off event.
    """
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    from travmap.sim.mission import mission_path, path_length, run_mission

    cfg = load_config(config)
    if out.parent and not out.parent.exists():
        raise TravmapError(f"{out}: the folder {out.parent} does not exist")
    planned = path_length(mission_path(cfg.sim.mission))
    expected_s = planned / cfg.sim.mission.speed_m_s
    progress = Progress(
        TextColumn("[bold]simulating[/bold]"),
        BarColumn(),
        TextColumn("{task.fields[sim]:.1f} sim s"),
        TextColumn("{task.fields[frames]} frames"),
        TextColumn("RTF {task.fields[rtf]:.1f}"),
        TimeElapsedColumn(),
        console=console,
        disable=quiet or as_json,
    )
    import time as _time

    start = _time.perf_counter()
    with progress:
        task = progress.add_task("sim", total=expected_s, sim=0.0, frames=0, rtf=0.0)

        def on_tick(t: float, frames: int) -> None:
            elapsed = _time.perf_counter() - start
            progress.update(
                task,
                completed=min(t, expected_s),
                sim=t,
                frames=frames,
                rtf=t / elapsed if elapsed > 0 else 0.0,
            )

        summary = run_mission(cfg, out, on_tick=on_tick)
    data = summary.as_dict()
    if as_json:
        typer.echo(json.dumps(data, indent=2))
        return
    if quiet:
        typer.echo(str(out))
        return
    from rich.table import Table

    table = Table(title=f"simulated mission -> {out}", show_header=False)
    table.add_row(
        "simulated",
        f"{data['sim_time_s']:.1f} s in {data['wall_time_s']:.1f} s (RTF {data['real_time_factor']:.1f})",
    )
    table.add_row(
        "path",
        f"{data['covered_m']:.2f} of {data['planned_m']:.2f} m ({100 * data['coverage']:.0f} %)",
    )
    table.add_row("frames", f"{data['frames']} ({data['rendered_fps']:.0f} rendered per second)")
    drop = data["drop_off"]
    table.add_row(
        "drop-off",
        "none"
        if drop is None
        else f"{drop['symptom']} at t = {drop['time_s']:.1f} s, ({drop['pose'][0]:.2f}, {drop['pose'][1]:.2f}) m; "
        f"causes: {', '.join(drop['causes']) or 'dynamics'}",
    )
    table.add_row(
        "log",
        f"{data['log_bytes'] / 1e6:.1f} MB ({data['log_mb_per_sim_minute']:.1f} MB per simulated minute)",
    )
    console.print(table)


@app.command("serve")
def serve(
    grid: Annotated[
        Path, typer.Argument(help="A traversability grid file (travmap's native .npz).")
    ],
    config: Annotated[
        Path | None, typer.Option("--config", "-c", help="YAML config (server, robot).")
    ] = None,
    host: Annotated[
        str | None, typer.Option(help="Address to bind (default: server.host).")
    ] = None,
    port: Annotated[int | None, typer.Option(help="TCP port (default: server.port).")] = None,
) -> None:
    """Serve a saved traversability grid to planners over HTTP (FastAPI; docs at /docs).

    A bearer token is required when the environment variable named by server.token_env is set.
    """
    import uvicorn

    from travmap.server import create_app
    from travmap.traversability import GridPublisher, load_grid

    cfg = load_config(config)
    publisher = GridPublisher(load_grid(grid))
    app_ = create_app(publisher, cfg)
    uvicorn.run(app_, host=host or cfg.server.host, port=port or cfg.server.port, log_level="info")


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
