"""How far the benchmark's hazard missions could be covered at best: the oracle's coverage.

For each hazard mission of ``tools/bench_missions.py`` (same seeds, hazards and wall width), the
physics on the TRUE wall at robot centres every 4 cm over the whole wall, at six headings
(``travmap.session.missions.oracle_coverage``): how far along the route a robot that knew the
wall could get through centres that hold at every heading, by the label (no fall and S_A at most
the drop-off class: what the advice keeps to), the same within the corridor the advice plans
its detours in (``session.corridor_width_m``), and by the fall alone; and driving the route
straight, heading along it, to its first pose where the label fails. No advice that keeps to
the label can cover more than ``label`` (nor than ``straight`` without a detour), so the
medians bound the benchmark's median coverage. With ``--bench F`` (a bench_missions JSON of the
same seeds) the advised and blind coverage are printed beside.

    python tools/mission_ceiling.py [--missions 20] [--first-seed 0] [--hazards 2]
                                    [--workers 2] [--bench r0.json] [--json F]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import warnings
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tools"))


def ceiling_of(task: tuple[int, int]) -> dict:
    seed, hazards = task
    warnings.simplefilter("ignore")
    import numpy as np
    from bench_missions import base_config

    from travmap.config import config_from_dict
    from travmap.session.build import advice_dropoff_above
    from travmap.session.missions import oracle_coverage, start_holds
    from travmap.sim.hazards import hazard_mission
    from travmap.sim.truth import TrueAdhesion

    mission = hazard_mission(seed, hazards=hazards)
    config = config_from_dict(mission.config_data(base_config()), f"hazard mission {seed}")
    truth = TrueAdhesion(mission.wall(), config)
    route = np.asarray(mission.route_m, dtype=float)
    above = advice_dropoff_above(config)
    return {
        "seed": seed,
        "roughness_class": mission.roughness_class,
        "inclination_deg": mission.inclination_deg,
        "hazard": mission.kinds,
        "start_holds": start_holds(truth, route, above),
        **asdict(
            oracle_coverage(
                truth, route, above, corridor_half_width_m=config.session.corridor_width_m / 2
            )
        ),  # fmt: skip
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--missions", type=int, default=20)
    parser.add_argument("--first-seed", type=int, default=0)
    parser.add_argument("--hazards", type=int, default=2, choices=(1, 2))
    parser.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1))
    parser.add_argument("--bench", type=Path, default=None, help="a bench_missions JSON")
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()
    import numpy as np

    bench = {}
    if args.bench is not None:
        try:
            outcomes = json.loads(args.bench.read_text())["outcomes"]
        except (OSError, ValueError, KeyError, TypeError) as exc:
            print(f"--bench {args.bench}: not a bench_missions JSON ({exc})", file=sys.stderr)
            return 2
        bench = {(o["seed"], o["advised"]): o for o in outcomes if "error" not in o}
    seeds = range(args.first_seed, args.first_seed + args.missions)
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        rows = list(pool.map(ceiling_of, [(s, args.hazards) for s in seeds]))
    print("| mission | class | incl deg | hazard | oracle: label / in the corridor / straight / fall | "
          "blind / advised coverage |")  # fmt: skip
    print("|---|---|---|---|---|---|")
    for r in rows:
        s = r["seed"]
        ran = [bench.get((s, a)) for a in (False, True)]
        ran_text = " / ".join("-" if o is None else f"{o['coverage']:.2f}" for o in ran)
        mark = "" if r["start_holds"] else " (start does not hold)"
        print(f"| {s}{mark} | {r['roughness_class']} | {r['inclination_deg']:.0f} | "
              f"{r['hazard']} | {r['label']:.2f} / {r['label_corridor']:.2f} / {r['straight']:.2f} / "
              f"{r['fall']:.2f} | "
              f"{ran_text} |")  # fmt: skip
    for title, subset in (("all missions", rows),
                          ("missions whose start holds", [r for r in rows if r["start_holds"]])):  # fmt: skip
        print(f"\n{title} ({len(subset)}):")
        for key in ("label", "label_corridor", "straight", "fall"):
            values = [r[key] for r in subset]
            print(
                f"  median oracle coverage, {key}: {np.median(values):.3f}; "
                f">= 0.8 in {sum(v >= 0.8 for v in values)}"
            )
        advised = [
            bench[(r["seed"], True)]["coverage"] for r in subset if (r["seed"], True) in bench
        ]
        if advised:
            print(
                f"  median advised coverage: {np.median(advised):.3f}; "
                f">= 0.8 in {sum(v >= 0.8 for v in advised)}"
            )
    if args.json is not None:
        args.json.write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
