"""The ``travmap`` command line (Typer).

User errors (bad config, missing file, bad value) print one line per problem
to stderr, prefixed ``travmap: error:``, and exit with code 2: never a traceback.
"""

from __future__ import annotations

import json
import sys
import warnings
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


def _console() -> Console:
    """Rich output; piped (not a terminal) it is never cut to 80 columns: tables keep their
    natural width, so every number comes through in full."""
    probe = Console()
    return probe if probe.is_terminal else Console(width=10_000, soft_wrap=True)


console = _console()
QUIET_HELP = "No progress and no tables: print only the path written (for scripts)."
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
    config: Annotated[Path, typer.Argument(help="YAML config of the session.")],
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help=QUIET_HELP)] = False,
    as_json: Annotated[bool, typer.Option("--json", help="Print the report as JSON.")] = False,
    serve: Annotated[
        bool,
        typer.Option(
            "--serve", help="Serve the live grid to planners over HTTP while the run goes on."
        ),
    ] = False,
    out: Annotated[
        Path | None,
        typer.Option("--out", "-o", help="Output folder (default: session.output_dir/run_name)."),
    ] = None,
    name: Annotated[
        str | None,
        typer.Option("--name", "-n", help="Run name: the folder session.output_dir/NAME."),
    ] = None,
) -> None:
    """Run a mapping session on the live simulator; outputs go to [bold]session.output_dir/run_name[/bold].

    The simulated robot drives the configured mission; stereo depth, odometry and fixes build the
    elevation map; the ring features ahead give the calibrated S_A per cell (the model file of
    [bold]model.path[/bold]); the tracker's advisories slow, stop or divert the robot. Written: the
    MCAP log (inputs, grid and map snapshots, tracker, advisories), map and grid (.npz and GeoTIFF),
    report.json and PNG figures.
    """
    from travmap.session import run_session

    if out is not None and name is not None:
        raise TravmapError("--out and --name: give one (--name is a folder in session.output_dir)")
    cfg = load_config(config)
    out_dir = (
        out
        if out is not None
        else Path(cfg.session.output_dir) / (name if name is not None else cfg.session.run_name)
    )
    servers = []

    def start_server(session) -> None:
        if serve:
            servers.append(_serve_in_background(session.publisher, cfg))

    limit = cfg.mission.duration_limit_s
    with _progress("simulating", quiet or as_json) as progress:
        task = progress.add_task("simulated s", total=None)
        try:
            report = run_session(
                cfg,
                out_dir,
                on_tick=lambda t, frames: progress.update(task, completed=min(t, limit)),
                on_session=start_server,
            )
        finally:
            for server in servers:
                server.should_exit = True
    _print_report(report, out_dir, quiet, as_json)


def _serve_in_background(publisher, cfg):
    import threading

    import uvicorn

    from travmap.server import create_app

    server = uvicorn.Server(
        uvicorn.Config(
            create_app(publisher, cfg),
            host=cfg.server.host,
            port=cfg.server.port,
            log_level="warning",
        )
    )
    threading.Thread(target=server.run, daemon=True, name="travmap-server").start()
    console.print(
        f"serving the live grid on http://{cfg.server.host}:{cfg.server.port}/v1/meta", style="dim"
    )
    return server


def _printed_for_scripts(data: dict, quiet_line: str, quiet: bool, as_json: bool) -> bool:
    """--json prints ``data``, --quiet prints ``quiet_line``; True when one of them did."""
    if as_json:
        typer.echo(json.dumps(data, indent=2))
    elif quiet:
        typer.echo(quiet_line)
    return as_json or quiet


def _print_report(report: dict, out_dir: Path, quiet: bool, as_json: bool) -> None:
    if _printed_for_scripts(report, str(out_dir), quiet, as_json):
        return
    from rich.table import Table

    mission = report["mission"]
    t = Table(title=f"session {out_dir}", show_header=False)
    if report.get("source") == "sim":
        t.add_row(
            "mission",
            f"{mission['covered_m']:.2f} of {mission['planned_m']:.2f} m "
            f"({100 * mission['coverage']:.0f} %), {mission['sim_time_s']:.1f} s simulated, "
            f"{mission['wall_time_s']:.1f} s wall",
        )
    else:
        t.add_row(
            "log",
            f"{mission['log_path']} ({mission['frames_replayed']} frames"
            f"{', truncated' if mission['log_truncated'] else ''})",
        )
    t.add_row("frames / measurements", f"{report['frames']} / {report['measurements']}")
    acc = report["map"]["accuracy_vs_truth"]
    if acc:
        t.add_row(
            "map vs truth",
            ", ".join(f"{k} {v:.4g}" for k, v in acc.items() if isinstance(v, int | float)),
        )
    pva = report["predicted_vs_actual"]
    if pva.get("samples"):
        t.add_row(
            "predicted vs actual S_A",
            f"MSE {pva['mse']:.4f}, bias {pva['bias']:+.3f} over {pva['samples']} ticks",
        )
    t.add_row(
        "advisories", ", ".join(f"{k} {v}" for k, v in report["advisory_counts"].items()) or "none"
    )
    t.add_row("drop-offs", str(len(report["drop_offs"])))
    latent = report.get("latent")
    if latent and latent["latent_updates"]:
        true = latent.get("true_sq_sub_range_m")
        t.add_row(
            "latent Sq_sub felt (seal-equivalent on the map)",
            f"{latent['sq_sub_median_m'] * 1e6:.0f} um (95 %: {latent['sq_sub_lo_m'] * 1e6:.0f}-"
            f"{latent['sq_sub_hi_m'] * 1e6:.0f}), {latent['latent_updates']} updates over "
            f"{latent['latent_driven_m']:.2f} m"
            + (f"; the wall's true {true[0] * 1e6:.0f}-{true[1] * 1e6:.0f} um" if true else ""),
        )
    t.add_row("stage time (s)", ", ".join(f"{k} {v:.1f}" for k, v in report["timings_s"].items()))
    console.print(t)
    console.print(f"outputs in [bold]{out_dir}[/bold]")


@app.command("replay")
def replay(
    log: Annotated[
        Path,
        typer.Argument(
            help="MCAP log of a run (`travmap run`, `travmap simulate`) or a ROS 2 bag (MCAP)."
        ),
    ],
    config: Annotated[
        Path | None,
        typer.Option(
            "--config",
            "-c",
            help="YAML config (default: the config recorded in a travmap log; the built-in "
            "defaults for a ROS 2 bag, which records none).",
        ),
    ] = None,
    source: Annotated[
        str,
        typer.Option(
            "--source",
            help="auto (from the file's schemas), travmap (a travmap log) or ros2 (a ROS 2 bag, "
            "topics from the ros2 section).",
        ),
    ] = "auto",
    out: Annotated[
        Path | None,
        typer.Option("--out", "-o", help="Output folder (default: output_dir/run_name-replay)."),
    ] = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help=QUIET_HELP)] = False,
    as_json: Annotated[bool, typer.Option("--json", help="Print the report as JSON.")] = False,
) -> None:
    """Replay a recorded log through the same session pipeline as `travmap run`.

    With the run's own config the map and grid files come out bit-identical. A truncated log
    (a run that was killed) replays up to its last complete message. A ROS 2 bag (e.g. `ros2 bag
    record -s mcap` of a RealSense) replays through the ROS 2 source: depth + CameraInfo or a
    rectified stereo pair, odometry, IMU, fixes; it has no ground truth.
    """
    import yaml

    from travmap.config import config_from_dict
    from travmap.io.mcap_log import LogReader
    from travmap.session import replay_session
    from travmap.sources_ros2 import is_ros2_bag

    if source not in ("auto", "travmap", "ros2"):
        raise TravmapError(f"--source: auto, travmap or ros2, got {source!r}")
    if not log.is_file():
        raise TravmapError(f"{log}: log file not found")
    if source == "auto":
        source = "ros2" if is_ros2_bag(log) else "travmap"
    if source == "ros2":
        cfg = load_config(config)
        out_dir = out if out is not None else Path(cfg.session.output_dir) / f"{log.stem}-replay"
        with _progress("replaying", quiet or as_json) as progress:
            task = progress.add_task("replayed s", total=None)
            report = replay_session(
                cfg, log, out_dir, lambda t: progress.update(task, completed=t), source="ros2"
            )
        _print_report(report, out_dir, quiet, as_json)
        return
    reader = LogReader(log)
    if config is not None:
        cfg = load_config(config)
    else:
        cfg = config_from_dict(
            yaml.safe_load(reader.config_yaml()) or {}, f"{log} (recorded config)", recorded=True
        )
    out_dir = (
        out if out is not None else Path(cfg.session.output_dir) / f"{cfg.session.run_name}-replay"
    )
    with _progress("replaying", quiet or as_json) as progress:
        task = progress.add_task("replayed s", total=None)
        report = replay_session(
            cfg, log, out_dir, on_frame_done=lambda t: progress.update(task, completed=t)
        )
    _print_report(report, out_dir, quiet, as_json)


export_app = typer.Typer(help="Export a run to other tools' formats.", no_args_is_help=True)
app.add_typer(export_app, name="export")


@export_app.command("ros2")
def export_ros2_cmd(
    run_dir: Annotated[Path, typer.Argument(help="A run folder of `travmap run`.")],
    out: Annotated[Path, typer.Option("--out", "-o", help="The ROS 2 bag (MCAP) to write.")],
    config: Annotated[
        Path | None,
        typer.Option("--config", "-c", help="YAML config (default: the run's config.yaml)."),
    ] = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help=QUIET_HELP)] = False,
    as_json: Annotated[
        bool, typer.Option("--json", help="Print the topic counts as JSON.")
    ] = False,
) -> None:
    """Write a run as a ROS 2 bag (MCAP, ros2msg schemas; no ROS install needed): the raw inputs
    under the ros2 section's topics (replayable with `travmap replay --source ros2`), /tf, the
    smoothed pose with covariance, advisories and tracker state (travmap_msgs), the grid and map
    as grid_map_msgs/GridMap, the map as PointCloud2, the planned and driven paths."""
    from travmap.session.ros2_export import export_ros2

    if out.parent and not out.parent.exists():
        raise TravmapError(f"{out}: the folder {out.parent} does not exist")
    counts = export_ros2(run_dir, out, None if config is None else load_config(config))
    if _printed_for_scripts({"out": str(out), "messages": counts}, str(out), quiet, as_json):
        return
    from rich.table import Table

    table = Table(title=f"ROS 2 bag -> {out}")
    table.add_column("topic")
    table.add_column("messages", justify="right")
    for topic, n in sorted(counts.items()):
        table.add_row(topic, str(n))
    console.print(table)


@app.command("survey")
def survey(
    config: Annotated[Path, typer.Argument(help="YAML config of the mission.")],
    as_json: Annotated[bool, typer.Option("--json", help="Print the report as JSON.")] = False,
) -> None:
    """The ground truth of a mission, without perception: physics S_A and causes at every pose along
    the path, true-surface ring features; writes survey.json, path.csv and ground_truth.png."""
    from travmap.survey import run_survey, write_survey

    cfg = load_config(config)
    out_dir = Path(cfg.session.output_dir) / f"{cfg.session.run_name}-survey"
    written = write_survey(run_survey(cfg), cfg, out_dir)
    report = json.loads((out_dir / "survey.json").read_text())
    if as_json:
        typer.echo(json.dumps(report, indent=2))
        return
    console.print_json(
        data={k: report[k] for k in ("poses", "s_a", "classes", "drop_offs", "drop_off_causes")}
    )
    for path in written:
        console.print(f"wrote {path}")


@app.command("simulate")
def simulate(
    config: Annotated[Path, typer.Argument(help="YAML config of the mission.")],
    out: Annotated[Path, typer.Option("--out", "-o", help="The MCAP log to write.")],
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help=QUIET_HELP)] = False,
    as_json: Annotated[bool, typer.Option("--json", help="Print the summary as JSON.")] = False,
) -> None:
    """Simulate the configured mission in pybullet and record it to an MCAP log (opens in Foxglove).

    The log holds the depth (and, with sim.record_stereo, left/right) images, camera
    calibration, the TF tree, odometry, inclinometer, georeference fixes, on-board adhesion
    measurements, the true pose and the true adhesion state, and any drop-off event.
    """
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    from travmap.route import mission_path, path_length
    from travmap.sim.mission import run_mission

    cfg = load_config(config)
    if out.parent and not out.parent.exists():
        raise TravmapError(f"{out}: the folder {out.parent} does not exist")
    planned = path_length(mission_path(cfg.mission))
    expected_s = planned / cfg.mission.speed_m_s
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


def _progress(description: str, quiet: bool):
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn

    return Progress(
        "[progress.description]{task.description}",
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        console=Console(stderr=True),
        disable=quiet,
        transient=False,
    )


@app.command("dataset")
def dataset(
    config: Annotated[
        Path, typer.Argument(help="YAML config with a [bold]dataset[/bold] section.")
    ],
    out: Annotated[Path, typer.Option("--out", "-o", help="The Parquet file to write.")],
    workers: Annotated[
        int | None,
        typer.Option(
            help="Local Dask worker processes (default: dataset.workers; 0 = in this process)."
        ),
    ] = None,
    scheduler: Annotated[
        str | None, typer.Option(help="Address of an existing Dask scheduler (tcp://host:8786).")
    ] = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help=QUIET_HELP)] = False,
    as_json: Annotated[bool, typer.Option("--json", help="Print the summary as JSON.")] = False,
) -> None:
    """Simulate the configured runs and write a training dataset (features on the PERCEIVED map,
    labels from the physics on the TRUE wall) as Parquet.

    The same config and seed give the same rows whatever the worker count.
    """
    from travmap.learning.dataset import generate_dataset, write_dataset

    cfg = load_config(config)
    if workers is not None and workers < 0:
        raise TravmapError(f"--workers must be >= 0, got {workers}")
    n_runs = sum(s.runs for s in cfg.dataset.splits.values())
    with _progress("simulating runs", quiet or as_json) as progress:
        task = progress.add_task("simulating runs", total=n_runs)
        table, meta = generate_dataset(
            cfg,
            workers=workers,
            scheduler=scheduler,
            on_run_done=lambda done, total: progress.update(task, completed=done),
        )
    write_dataset(table, meta, out)
    summary = {
        "out": str(out),
        "rows": len(table),
        "runs": len(meta["runs"]),
        "class_counts": meta["class_counts"],
    }
    if _printed_for_scripts(summary, str(out), quiet, as_json):
        return
    from rich.table import Table

    t = Table(title=f"dataset {out}")
    for col in ("split", "rows", "safe", "risky", "drop_off"):
        t.add_column(col)
    for split, counts in meta["class_counts"].items():
        t.add_row(
            split,
            str(sum(counts.values())),
            *(str(counts[k]) for k in ("safe", "risky", "drop_off")),
        )
    console.print(t)
    console.print(f"wrote {out}")


@app.command("train")
def train(
    config: Annotated[Path, typer.Argument(help="YAML config (model, adhesion, features).")],
    data: Annotated[
        Path, typer.Option("--data", "-d", help="Dataset (Parquet) from `travmap dataset`.")
    ],
    out: Annotated[Path, typer.Option("--out", "-o", help="The model file (.skops) to write.")],
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help=QUIET_HELP)] = False,
    as_json: Annotated[bool, typer.Option("--json", help="Print the metrics as JSON.")] = False,
    scheduler: Annotated[
        str | None,
        typer.Option(
            help="Run the grid searches' folds on this Dask scheduler (tcp://host:8786) "
            "through joblib; model.n_jobs sets how many run at once."
        ),
    ] = None,
) -> None:
    """Train the paper's models and the deployed calibrated SVR; save them with skops."""
    from travmap.adhesion.models import save_model
    from travmap.cluster import joblib_on_dask
    from travmap.learning.dataset import read_dataset
    from travmap.learning.training import (
        evaluate_models,
        in_mission_metrics,
        model_metadata,
        physics_calibration_prior,
        train_models,
    )

    cfg = load_config(config)
    table, meta, digest = read_dataset(data)
    log = (
        (lambda msg: None) if quiet or as_json else (lambda msg: console.print(f"[dim]{msg}[/dim]"))
    )
    with joblib_on_dask(scheduler):
        bundle, info = train_models(table, cfg, log=log)
    metrics = evaluate_models(bundle, table, cfg)
    prior = physics_calibration_prior(table, cfg)
    in_mission = in_mission_metrics(bundle, table, cfg, physics_prior=prior)
    save_model(out, bundle, model_metadata(cfg, meta, digest, info, metrics, in_mission, prior))
    if not _printed_for_scripts(metrics, str(out), quiet, as_json):
        _print_metrics(metrics)
        _print_in_mission(in_mission)
        console.print(f"wrote {out} ({out.stat().st_size / 1e6:.2f} MB)")


def _print_metrics(metrics: dict) -> None:
    from rich.table import Table

    from travmap.learning.training import TABLE_HEADER, metrics_table

    t = Table(
        title="adhesion models (paper protocol: train = normed walls, test = realistic walls)"
    )
    for col in TABLE_HEADER:
        t.add_column(col, justify="left" if col in ("model", "set") else "right")
    for row in metrics_table(metrics):
        t.add_row(*row)
    console.print(t)


def _print_in_mission(result: dict | None) -> None:
    from rich.table import Table

    from travmap.learning.training import IN_MISSION_HEADER, in_mission_table

    if result is None:
        console.print(
            "in-mission protocol: this dataset has no in-mission columns (made before the latent "
            "stage); make it again with `travmap dataset`"
        )
        return
    t = Table(
        title=f"in-mission protocol ({result['split']}: each sample from the map and what the "
        "robot had felt when it was lookahead_m short of it), by distance driven on the wall"
    )
    for col in IN_MISSION_HEADER:
        t.add_column(col, justify="left" if col in ("driven", "predictor") else "right")
    for row in in_mission_table(result):
        t.add_row(*row)
    console.print(t)


@app.command("evaluate")
def evaluate_cmd(
    model: Annotated[Path, typer.Argument(help="Model file (.skops) from `travmap train`.")],
    data: Annotated[Path, typer.Option("--data", "-d", help="Dataset (Parquet) to evaluate on.")],
    config: Annotated[
        Path | None, typer.Option("--config", "-c", help="YAML config (class thresholds).")
    ] = None,
    figures: Annotated[
        Path | None,
        typer.Option("--figures", help="Folder for the Fig. 5/6 PNGs (default: beside the model)."),
    ] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print the metrics as JSON.")] = False,
) -> None:
    """Print the paper's comparison (per model, train and test: MSE, R2, class precision and
    recall, drop-off recall, interval coverage and width) and write the figures."""
    from travmap.adhesion.models import check_features, load_model, map_resolution_mismatch
    from travmap.learning.dataset import read_dataset
    from travmap.learning.training import (
        dataset_map_resolution_m,
        evaluate_models,
        in_mission_metrics,
        write_figures,
    )
    from travmap.surface.matrix import FEATURE_COLUMNS

    cfg = load_config(config)
    bundle, meta = load_model(model)
    check_features(meta, FEATURE_COLUMNS)
    table, data_meta, _ = read_dataset(data)
    mismatch = map_resolution_mismatch(meta, dataset_map_resolution_m(data_meta))
    if mismatch is not None:
        warnings.warn(f"{data}: {mismatch}", stacklevel=2)
    metrics = evaluate_models(bundle, table, cfg)
    in_mission = in_mission_metrics(
        bundle, table, cfg, physics_prior=meta.get("physics_calibration_prior")
    )
    fig_dir = figures if figures is not None else model.parent / f"{model.stem}_figures"
    written = write_figures(bundle, table, cfg, fig_dir)
    if as_json:
        typer.echo(
            json.dumps(
                {
                    "metrics": metrics,
                    "in_mission": in_mission,
                    "figures": [str(p) for p in written],
                },
                indent=2,
            )
        )
        return
    _print_metrics(metrics)
    _print_in_mission(in_mission)
    for p in written:
        console.print(f"wrote {p}")


@config_app.command("show")
def config_show(config: ConfigArg = None) -> None:
    """Print the effective config (every default filled in) as YAML."""
    typer.echo(config_to_yaml(load_config(config)), nl=False)


@config_app.command("check")
def config_check(config: Annotated[Path, typer.Argument(help="YAML config file.")]) -> None:
    """Validate a config file and the files it names (model, wall); exit 0 when it is valid, 2
    with every problem listed otherwise (unknown and duplicate keys, bad values, missing files)."""
    from travmap.config import missing_files

    problems = missing_files(load_config(config))
    if problems:
        raise TravmapError("\n".join(f"{config}: {p}" for p in problems))
    typer.echo(f"{config}: valid")


@config_app.command("schema")
def config_schema() -> None:
    """Print the JSON schema of the config."""
    typer.echo(json.dumps(config_json_schema(), indent=2))


@config_app.command("reference")
def config_reference() -> None:
    """Print the config reference (Markdown), generated from the schema."""
    from travmap.config.reference import config_reference_markdown

    typer.echo(config_reference_markdown(), nl=False)


def _warning_line(message, category, filename, lineno, line=None) -> str:
    """A warning as the CLI prints it: one line, no source location."""
    return f"travmap: warning: {message}\n"


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``travmap`` script."""
    warnings.formatwarning = _warning_line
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
