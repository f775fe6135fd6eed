"""The cluster path: `dask scheduler` and `dask worker` as separate processes on loopback, and
`travmap dataset` / `travmap train` with --scheduler give what a single process gives."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest
import yaml

from travmap.cli import main
from travmap.cluster import dask_client
from travmap.errors import TravmapError


@pytest.fixture(scope="module")
def scheduler(tmp_path_factory):
    """A scheduler and one `dask worker` with two worker processes, all started as commands."""
    folder = tmp_path_factory.mktemp("cluster")
    info = folder / "scheduler.json"
    dask = str(Path(sys.executable).parent / "dask")
    common = {"cwd": folder, "stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
    procs = [
        subprocess.Popen(
            [
                dask,
                "scheduler",
                "--host",
                "127.0.0.1",
                "--port",
                "0",
                "--dashboard-address",
                ":0",
                "--scheduler-file",
                str(info),
            ],
            **common,
        )
    ]
    try:
        deadline = time.monotonic() + 60
        while not info.exists():
            assert time.monotonic() < deadline, "the scheduler did not start"
            time.sleep(0.1)
        address = json.loads(info.read_text())["address"]
        procs.append(
            subprocess.Popen(
                [
                    dask,
                    "worker",
                    address,
                    "--nworkers",
                    "2",
                    "--nthreads",
                    "1",
                    "--host",
                    "127.0.0.1",
                    "--no-dashboard",
                ],
                **common,
            )
        )
        with dask_client(address) as client:
            client.wait_for_workers(2, timeout=120)
        yield address
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in procs:
            p.wait(timeout=30)


@pytest.mark.slow
def test_dataset_and_grid_search_on_a_cluster_match_one_process(
    scheduler, tiny_dataset, tiny_dataset_dict, tmp_path, capsys
):
    _, local_table, _ = tiny_dataset  # made in this process (workers: 0)
    cfg = tmp_path / "c.yaml"
    cfg.write_text(yaml.safe_dump(tiny_dataset_dict))  # sorted keys: the splits in another order
    data = tmp_path / "cluster.parquet"
    assert main(["dataset", str(cfg), "--out", str(data), "--scheduler", scheduler, "--quiet"]) == 0

    def by_run(table):
        return table.sort_values(["split", "run", "sample"], kind="stable").reset_index(drop=True)

    pd.testing.assert_frame_equal(by_run(pd.read_parquet(data)), by_run(local_table))

    def train(*extra):
        assert (
            main(
                [
                    "train",
                    str(cfg),
                    "--data",
                    str(data),
                    "--out",
                    str(tmp_path / "m.skops"),
                    "--json",
                    *extra,
                ]
            )
            == 0
        )
        return json.loads(capsys.readouterr().out)

    capsys.readouterr()
    on_cluster = train("--scheduler", scheduler)
    with dask_client(scheduler) as client:
        prefixes = client.run_on_scheduler(
            lambda dask_scheduler: list(dask_scheduler.task_prefixes)
        )
    assert any("batch" in p.lower() or "joblib" in p.lower() for p in prefixes), prefixes
    here = train()
    a, b = _leaves(_untimed(on_cluster)), _leaves(_untimed(here))
    assert a.keys() == b.keys()
    differ = {k: (a[k], b[k]) for k in a if a[k] != b[k] and not (_nan(a[k]) and _nan(b[k]))}
    assert not differ, differ


def _nan(value) -> bool:
    return isinstance(value, float) and math.isnan(value)


def _leaves(tree, prefix=""):
    if isinstance(tree, dict):
        out = {}
        for k, v in tree.items():
            out.update(_leaves(v, f"{prefix}/{k}"))
        return out
    return {prefix: tree}


def _untimed(metrics):
    """The metrics without the prediction timings, floats to 6 significant digits: the
    cluster's workers sum in another order (one BLAS thread each) and may differ in the last
    bits, never in a digit that matters."""
    if isinstance(metrics, dict):
        return {k: _untimed(v) for k, v in metrics.items() if not k.endswith("_s")}
    if isinstance(metrics, float):
        return float(f"{metrics:.6g}")
    return metrics


def test_an_unreachable_scheduler_is_named():
    with pytest.raises(TravmapError, match="tcp://127.0.0.1:9: cannot reach the Dask scheduler"):
        with dask_client("tcp://127.0.0.1:9"):
            pass
