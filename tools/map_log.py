"""Map a recorded mission log and measure the map against the true wall.

Replays LOG.mcap (the config and the wall's seed come from its metadata) into
the mapper, then prints the height RMSE of measured and interpolated cells, the
calibration (fractions of true heights within 1 and 2 sigma), the map as the ring
features see it (``*_local``: on the seal ring centred every 2 cm along the route,
each ring's best-fit plane removed from map and truth; ``sq_ratio_median``: the
levelled map's Sq over the levelled truth's), the frames fused by camera, the
smoother's statistics and timings. With --slip T,DX,DY the odometry is shifted by (DX, DY)
from time T on, as a slip would.

    python tools/map_log.py LOG.mcap [--slip 60,0.1,0] [--set map.cell_sigma_floor_m=0.0007] [--out map.npz]
"""

from __future__ import annotations

import argparse
import json
import time
import warnings
from pathlib import Path

import yaml

from travmap import polyline
from travmap.config import apply_overrides, config_from_dict
from travmap.errors import ConfigError
from travmap.io.mcap_log import LogReader
from travmap.mapping.mapper import Mapper, local_accuracy, map_accuracy
from travmap.route import mission_path
from travmap.sim.fields import downsample_mean
from travmap.sim.surfaces import wall_from_config
from travmap.sources import replay_log
from travmap.surface.masks import seal_ring


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("log", type=Path)
    parser.add_argument("--slip", help="T,DX,DY: shift the odometry by (DX, DY) m from time T s on")
    parser.add_argument("--out", type=Path, help="write the map (native format)")
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a config key (dotted path, YAML value), e.g. map.cell_sigma_floor_m=0.0007",
    )
    args = parser.parse_args()
    warnings.simplefilter("ignore")
    reader = LogReader(args.log)
    data = yaml.safe_load(reader.config_yaml())
    try:
        config = config_from_dict(apply_overrides(data, args.set), f"{args.log} (metadata + --set)")
    except ConfigError as exc:
        parser.error(str(exc))
    mapper = Mapper(config)
    slip = tuple(float(v) for v in args.slip.split(",")) if args.slip else None

    def on_message(topic, t, data):
        if slip is not None and topic == "/odometry" and t >= slip[0]:
            data = {**data, "x_m": data["x_m"] + slip[1], "y_m": data["y_m"] + slip[2]}
        mapper.handle(topic, t, data)

    started = time.perf_counter()
    frames = replay_log(reader, on_message, mapper.on_frame)
    mapper.finish_refusion()
    elapsed = time.perf_counter() - started
    wall = wall_from_config(config.sim.wall)
    factor = int(round(config.map.resolution_m / wall.resolution_m))
    truth = downsample_mean(wall.heights_m, factor)
    accuracy = map_accuracy(mapper.map, truth)
    route = mission_path(config.mission)
    centres, _ = polyline.points_between(route, 0.0, polyline.length(route), 0.02)
    local = local_accuracy(
        mapper.map,
        truth,
        seal_ring(config.robot, config.map.resolution_m),
        mapper.map.cells_of(centres),
        config.features.min_coverage,
    )
    stats = mapper.smoother.stats
    print(
        json.dumps(
            {
                "log": str(args.log),
                "frames": frames,
                "replay_s": round(elapsed, 1),
                "fuse_ms_per_frame": round(
                    1e3 * mapper.stats.fuse_time_s / max(mapper.stats.frames, 1), 2
                ),
                "icp_ms_per_keyframe": round(
                    1e3 * mapper.stats.registration_time_s / max(stats.icp_used, 1), 1
                ),
                "keyframes": stats.keyframes,
                "fixes_used": stats.fixes_used,
                "fixes_rejected": stats.fixes_rejected,
                "icp_used": stats.icp_used,
                "refusions": mapper.stats.refusions,
                "frames_by_camera": mapper.stats.frames_by_camera,
                **accuracy,
                **local,
            },
            indent=2,
        )
    )
    if args.out:
        mapper.map.save(args.out)


if __name__ == "__main__":
    main()
