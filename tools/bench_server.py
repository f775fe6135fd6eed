"""Benchmark: the planners' HTTP API on loopback while snapshots are being replaced.

Starts `travmap serve` on a 5 m x 5 m grid at 5 mm (1 M cells) in a child
process on 127.0.0.1 (a free port), with a background task that republishes the
grid every 50 ms. Then, from this process, with 1 and 8 concurrent clients
(threads, each with its own connection), for a bounded time each:
single-point GET /v1/point requests per second, and batched
POST /v1/points/binary (100,000 points per request) points per second.
Every loop is bounded in count and time, and only loopback is used.

    python tools/bench_server.py [--seconds 3]
"""

from __future__ import annotations

import argparse
import contextlib
import socket
import subprocess
import sys
import tempfile
import textwrap
import threading
import time
from pathlib import Path

import numpy as np

SERVER = textwrap.dedent("""
    import sys, threading, time, numpy as np, uvicorn
    from travmap.config import config_from_dict
    from travmap.server import create_app
    from travmap.traversability import GridPublisher, load_grid
    grid = load_grid(sys.argv[1])
    publisher = GridPublisher(grid)
    app = create_app(publisher, config_from_dict({"server": {"max_points_per_request": 200000,
                                                           "max_request_bytes": 4000000}}))
    def republish():
        while True:
            time.sleep(0.05)
            publisher.publish(grid)
    threading.Thread(target=republish, daemon=True).start()
    uvicorn.run(app, host="127.0.0.1", port=int(sys.argv[2]), log_level="warning")
""")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def run_clients(n_clients: int, seconds: float, make_request) -> tuple[int, int]:
    """(requests, items) done by n_clients threads in `seconds` (bounded: at most 10^6 requests each).

    Each client is a keep-alive connection of the standard library's http.client, the
    cheapest Python client, so that the figure is the server's rather than the client's.
    """
    import http.client

    done = [0] * n_clients
    items = [0] * n_clients
    deadline = time.perf_counter() + seconds

    def worker(k: int) -> None:
        host, port = BASE.removeprefix("http://").split(":")
        with contextlib.closing(http.client.HTTPConnection(host, int(port), timeout=10.0)) as conn:
            for _ in range(1_000_000):
                if time.perf_counter() >= deadline:
                    break
                items[k] += make_request(conn)
                done[k] += 1

    threads = [threading.Thread(target=worker, args=(k,)) for k in range(n_clients)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    return sum(done), sum(items)


BASE = ""


def main() -> None:
    global BASE
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--seconds", type=float, default=3.0)
    args = parser.parse_args()
    from travmap.traversability import TraversabilityGrid, save_grid

    rng = np.random.default_rng(0)
    s_a = rng.uniform(0.2, 0.6, (1000, 1000))
    grid = TraversabilityGrid.from_layers(
        0.005, (-2.5, 0.0), s_a, s_a - 0.05, s_a + 0.05, np.zeros_like(s_a)
    )
    with tempfile.TemporaryDirectory() as tmp:
        path = save_grid(grid, Path(tmp) / "grid.npz")
        port = free_port()
        BASE = f"http://127.0.0.1:{port}"
        server = subprocess.Popen([sys.executable, "-c", SERVER, str(path), str(port)])
        try:
            import httpx

            for _ in range(100):  # wait for the server, bounded
                try:
                    httpx.get(BASE + "/v1/meta", timeout=0.5)
                    break
                except httpx.HTTPError:
                    time.sleep(0.1)
            batch = rng.uniform([-2.4, 0.1], [2.4, 4.9], (100_000, 2)).astype("<f4").tobytes()

            def one_point(conn) -> int:
                conn.request("GET", "/v1/point?x_m=0.1&y_m=1.2")
                r = conn.getresponse()
                r.read()
                if r.status != 200:
                    raise RuntimeError(f"point: HTTP {r.status}")
                return 1

            def batched(conn) -> int:
                conn.request(
                    "POST",
                    "/v1/points/binary",
                    body=batch,
                    headers={"content-type": "application/octet-stream"},
                )
                r = conn.getresponse()
                data = r.read()
                if r.status != 200:
                    raise RuntimeError(f"batch: HTTP {r.status}")
                return len(data) // 20

            print("travmap serve on loopback, grid 1000 x 1000 cells, republished every 50 ms")
            print(f"{'query':<34}{'clients':>8}{'requests/s':>12}{'points/s':>14}")
            for clients in (1, 8):
                n, items = run_clients(clients, args.seconds, one_point)
                print(
                    f"{'single point (GET /v1/point)':<34}{clients:>8}{n / args.seconds:>12,.0f}{items / args.seconds:>14,.0f}"
                )
            for clients in (1, 8):
                n, items = run_clients(clients, args.seconds, batched)
                print(
                    f"{'batch of 100k (binary)':<34}{clients:>8}{n / args.seconds:>12,.1f}{items / args.seconds:>14,.0f}"
                )
            print("targets: >= 2,000 single-point requests/s; >= 1,000,000 points/s batched")
        finally:
            server.terminate()
            server.wait(timeout=10)


if __name__ == "__main__":
    main()
