"""Benchmark: drop-offs prevented, over many seeded hazard missions, each run blind and advised.

Each mission (``travmap.sim.hazards.hazard_mission``) is a realistic wall of its own seed (the
classes C0-C3 and the inclinations 0-135 deg cycle with the seed), a 2.6 m route up it, and two
hazards from the generator's families (lump, pit, ledge, spall, joint, C3 patch, bug-hole
field), each up to 0.25 m beside the route: the first 40-70 % along it, the second, of another
kind, 75-95 % along it. ``--hazards 1`` leaves the second out (the benchmark before session 25:
fewer than half its blind runs dropped off, too few to show what the advice prevents). Every
mission runs twice through a session of the default config: blind (the robot ignores the
advice) and advised. An alarm is judged along the route it judged: the plan with the detours
taken before it.

Printed per mission and in total: drop-offs blind and advised (and whether one came after a
detour), path coverage, detours, stops / detours / look-arounds where the route within the
lookahead was truly safe (false alarms, judged by the physics on the true wall) and, looser,
alarms with no hazard within the lookahead (none of the mission's hazards, nor a wall that
cannot hold there, nor the wall under the seal as the robot stood then:
``travmap.session.missions.judge_alarm``, nor the place where the blind run of the same mission
dropped off: ``without_hazard_given_blind``), time. Missions
whose start does not hold (the physics on the true wall at the start pose: drop-off, or S_A in the
drop-off class) are marked: there the robot is in trouble before it moves, and the totals are
given over all missions and over those whose start holds. Every run starts on the safety rope
(``mission.release_check_s``); an advised robot whose advice is still a stop then is never let
go ("not released": it ends blocked there), a blind one is let go regardless.

    python tools/bench_missions.py [--missions 20] [--first-seed 0] [--hazards 2] [--workers 2]
                                   [--json out.json] [--blind-from earlier.json]
                                   [--set KEY=VALUE ...]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
import warnings
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def base_config(overrides: list[str] = ()) -> dict:
    """The default config as plain mappings, with ``--set`` overrides (dotted KEY=VALUE)."""
    import yaml

    from travmap.config import apply_overrides

    data = yaml.safe_load((REPO / "configs" / "default.yaml").read_text())
    data["model"]["path"] = str(REPO / "data" / "models" / "default.skops")
    data.setdefault("features", {})["threads"] = 1  # one core per mission process
    return apply_overrides(data, list(overrides))


def run_one(task: tuple[int, bool, str, list[str], int, float]) -> dict:
    seed, advised, out_root, overrides, hazards, wall_width_m = task
    warnings.simplefilter("ignore")
    from travmap.session.missions import run_hazard_mission
    from travmap.sim.hazards import hazard_mission

    name = f"m{seed:03d}_{'advised' if advised else 'blind'}"
    try:
        outcome = run_hazard_mission(
            hazard_mission(seed, hazards=hazards, wall_width_m=wall_width_m),
            base_config(overrides),
            advised,
            Path(out_root) / name,
        )
    except Exception as exc:  # one run's failure must not lose the others' outcomes
        import traceback

        return {"seed": seed, "advised": advised, "error": f"{type(exc).__name__}: {exc}",
                "traceback": traceback.format_exc()}  # fmt: skip
    return outcome.as_dict()


def _totals(by: dict, seeds: list[int]) -> dict:
    """The benchmark's figures over ``seeds`` (outcomes ``by[(seed, advised)]``)."""
    import numpy as np

    blind = [by[(s, False)] for s in seeds]
    advised = [by[(s, True)] for s in seeds]
    alarms = sum(o["alarms"] for o in advised)
    false = sum(o["false_alarms"] for o in advised)
    no_hazard = sum(o.get("alarms_without_hazard", 0) for o in advised)

    def median(values: list[float]) -> float:
        return round(float(np.median(values)), 3) if values else float("nan")

    return {
        "missions": len(blind),
        "blind_drop_offs": sum(o["drop_off"] is not None for o in blind),
        "advised_drop_offs": sum(o["drop_off"] is not None for o in advised),
        "advised_drop_offs_after_a_detour": sum(o["drop_off_after_detour"] for o in advised),
        "median_coverage_blind": median([o["coverage"] for o in blind]),
        "median_coverage_advised": median([o["coverage"] for o in advised]),
        "advised_blocked": sum(o["blocked"] for o in advised),
        "advised_not_released": sum(not o.get("released", True) for o in advised),
        "advised_detours": sum(o["detours"] for o in advised),
        "alarms": alarms,
        "false_alarms": false,
        "false_alarm_share": round(false / alarms, 3) if alarms else 0.0,
        "alarms_without_hazard": no_hazard,
        "alarms_without_hazard_share": round(no_hazard / alarms, 3) if alarms else 0.0,
    }


def recount_without_hazard(by: dict, seeds, config) -> None:
    """Each advised outcome's ``alarms_without_hazard`` with its blind run known: an alarm that
    looked at the place where the blind run dropped off had a hazard ahead
    (``travmap.session.missions.without_hazard_given_blind``). Outcomes written before alarms
    were recorded one by one keep their count; a record without its own route is judged along
    the plan (the same for every hazard count and wall width). ``config``: the benchmark's (its
    tracker's lookahead, the robot's seal)."""
    from travmap.session.missions import without_hazard_given_blind
    from travmap.sim.hazards import hazard_mission

    for s in seeds:
        advised = by[(s, True)]
        if advised.get("alarm_records") is None:
            continue
        advised["alarms_without_hazard_judged"] = advised["alarms_without_hazard"]
        advised["alarms_without_hazard"] = without_hazard_given_blind(
            advised["alarm_records"], by[(s, False)]["drop_off"],
            hazard_mission(s).route_m, config.tracker.lookahead_m,
            config.robot.outer_seal_outer_radius_m,
        )  # fmt: skip


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--missions", type=int, default=20)
    parser.add_argument("--first-seed", type=int, default=0)
    parser.add_argument(
        "--hazards",
        type=int,
        choices=(1, 2),
        default=2,
        help="hazards per mission: 2 (40-70 %% and 75-95 %% along the route, of two kinds) or 1 "
        "(the first only, as the benchmark ran before session 25); the wall and the first hazard "
        "are the same either way",
    )
    from travmap.sim.hazards import DEFAULT_WALL_WIDTH_M, MIN_WALL_WIDTH_M, hazard_mission

    parser.add_argument(
        "--wall-width-m",
        type=float,
        default=DEFAULT_WALL_WIDTH_M,
        help="the walls' width across the route (m; at least 1): the room a detour has beside "
        "it. A wall of another width is another draw of the generator",
    )
    parser.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1))
    parser.add_argument("--out", type=Path, default=None, help="keep the runs' outputs here")
    parser.add_argument("--json", type=Path, default=None, help="write the outcomes as JSON")
    parser.add_argument(
        "--blind-from",
        type=Path,
        default=None,
        help="take the blind runs from this earlier --json file instead of simulating them again "
        "(a blind robot ignores the advice: a change to the advice does not change them; a --set "
        "of a sim key does)",
    )
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a config key of every run (dotted path, YAML value), e.g. "
        "--set tracker.look_around=false",
    )
    args = parser.parse_args()
    from travmap.config import config_from_dict
    from travmap.errors import ConfigError

    try:
        config = config_from_dict(base_config(args.set), "the benchmark's config (+ --set)")
    except ConfigError as exc:
        parser.error(str(exc))

    if not args.wall_width_m >= MIN_WALL_WIDTH_M:
        parser.error(
            f"--wall-width-m must be at least {MIN_WALL_WIDTH_M} m, got {args.wall_width_m}"
        )
    seeds = range(args.first_seed, args.first_seed + args.missions)
    earlier = {}
    if args.blind_from is not None:
        try:
            stored = json.loads(args.blind_from.read_text())["outcomes"]
        except (OSError, ValueError, KeyError, TypeError) as exc:
            print(
                f"--blind-from {args.blind_from}: not a bench_missions --json file ({exc})",
                file=sys.stderr,
            )
            return 2
        earlier = {o["seed"]: o for o in stored if not o["advised"]}
        missing = [s for s in seeds if s not in earlier]
        if missing:
            print(
                f"--blind-from {args.blind_from}: no blind run of mission(s) {missing}",
                file=sys.stderr,
            )
            return 2
        other = [
            s
            for s in seeds
            if earlier[s].get("hazard") != hazard_mission(s, hazards=args.hazards).kinds
            or earlier[s].get("wall_width_m", DEFAULT_WALL_WIDTH_M) != args.wall_width_m
        ]
        if other:
            print(
                f"--blind-from {args.blind_from}: mission(s) {other} ran with other hazards than "
                f"--hazards {args.hazards} places, or on walls of another width than "
                f"--wall-width-m {args.wall_width_m}",
                file=sys.stderr,
            )
            return 2
    started = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        root = args.out or Path(tmp)
        modes = (True,) if earlier else (False, True)
        tasks = [
            (s, advised, str(root), args.set, args.hazards, args.wall_width_m)
            for s in seeds
            for advised in modes
        ]
        with ProcessPoolExecutor(args.workers) as pool:
            outcomes = list(pool.map(run_one, tasks))
    outcomes += [earlier[s] for s in seeds] if earlier else []
    wall_s = time.perf_counter() - started
    failed = [o for o in outcomes if "error" in o]
    for o in failed:
        print(f"mission {o['seed']} {'advised' if o['advised'] else 'blind'} FAILED: "
              f"{o['error']}\n{o['traceback']}", file=sys.stderr)  # fmt: skip
    if failed:
        if args.json:
            args.json.write_text(json.dumps({"outcomes": outcomes}, indent=2))
        print(f"{len(failed)} run(s) failed (above); the others are in --json", file=sys.stderr)
        return 1
    by = {(o["seed"], o["advised"]): o for o in outcomes}
    recount_without_hazard(by, seeds, config)
    header = ("mission | class | incl deg | hazard | blind: drop-off / coverage | advised: drop-off "
              "/ coverage / detours / alarms (false) / time s")  # fmt: skip
    print(f"| {header} |")
    print("|" + "---|" * 6)
    for s in seeds:
        b, a = by[(s, False)], by[(s, True)]

        def drop(o):
            d = o["drop_off"]
            return "-" if d is None else f"{d['symptom']} ({', '.join(d['causes'])})"

        print(
            f"| {s}{'' if a['start_holds'] else ' (start does not hold)'} | "
            f"{a['roughness_class']} | {a['inclination_deg']:.0f} | {a['hazard']} | "
            f"{drop(b)} / {b['coverage']:.2f} | {drop(a)}{' after a detour' if a['drop_off_after_detour'] else ''}"
            f"{'' if a.get('released', True) else ' (not released)'}"
            f" / {a['coverage']:.2f} / {a['detours']} / {a['alarms']} ({a['false_alarms']}) / "
            f"{a['wall_time_s']:.0f} |"
        )
    totals = {"all missions": _totals(by, list(seeds))}
    holding = [s for s in seeds if by[(s, True)]["start_holds"]]
    totals["missions whose start holds"] = _totals(by, holding)
    for title, part in totals.items():
        print(f"\n{title}:")
        for k, v in part.items():
            print(f"{k:>34}: {v}")
    print(f"{'wall_time_s':>34}: {wall_s:.1f}")
    if args.json:
        args.json.write_text(json.dumps({"outcomes": outcomes, "totals": totals}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
