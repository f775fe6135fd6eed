import os
from pathlib import Path

import pytest


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(items):
    """Work units for pytest-xdist (``--dist loadgroup``): a test file is one unit, unless its
    tests name their own ``xdist_group`` (the value scenarios: one unit per simulated mission).
    Units holding slow tests go first, so the longest start early and the short ones fill in."""
    for item in items:
        if item.get_closest_marker("xdist_group") is None:
            item.add_marker(pytest.mark.xdist_group(item.nodeid.split("::")[0]))
    group = {id(item): item.get_closest_marker("xdist_group").args[0] for item in items}
    slow_groups = {group[id(item)] for item in items if item.get_closest_marker("slow")}
    items.sort(key=lambda item: group[id(item)] not in slow_groups)  # stable: file order kept


@pytest.fixture(scope="session")
def repo_root() -> Path:
    return Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session")
def load_tool(repo_root):
    """load_tool(name): a script of tools/ (not a package) as a module, to test its functions."""
    import importlib.util

    def load(name: str):
        spec = importlib.util.spec_from_file_location(name, repo_root / "tools" / f"{name}.py")
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        return module

    return load


TINY_DATASET = {
    "dataset": {
        "seed": 3,
        "splits": {
            "train": {"family": "normed", "runs": 4, "inclinations_deg": [0.0, 90.0]},
            "test": {"family": "realistic", "runs": 1, "inclinations_deg": [90.0]},
        },
        "wall_size_m": [1.3, 2.5],
        "path_length_m": 1.4,  # long enough that the later samples have felt the wall
        "samples_per_run": 24,
        "lateral_range_m": 0.1,
        "workers": 0,
    },
    "model": {"cv_folds": 2, "calibration_fraction": 0.5, "n_jobs": None},
}


@pytest.fixture(scope="session")
def tiny_dataset_dict():
    return TINY_DATASET


@pytest.fixture(scope="session")
def tiny_dataset(tmp_path_factory):
    """A five-run dataset (four normed training runs, one realistic test run), made in-process
    once per test session: the first pytest-xdist worker to need it writes it to the session's
    shared temporary folder (under a file lock), the others read that file."""
    import fcntl

    from travmap.config import config_from_dict
    from travmap.learning.dataset import generate_dataset, read_dataset, write_dataset

    config = config_from_dict(TINY_DATASET)
    shared = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        shared = shared.parent  # the same for every worker of this session, and only of it
    path = shared / "tiny_dataset.parquet"
    with open(shared / "tiny_dataset.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not path.exists():
            table, metadata = generate_dataset(config, workers=0)
            write_dataset(table, metadata, path)
            back, _, _ = read_dataset(path)
            assert back.equals(table), "the dataset file does not give back the rows it was given"
    table, metadata, _ = read_dataset(path)
    return config, table, metadata


@pytest.fixture()
def client(monkeypatch):
    """(test client of the planners' app, its publisher) over the demo grid of server_app."""
    from server_app import app_client

    return app_client(monkeypatch)
