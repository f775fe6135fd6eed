"""tools/bench_missions.py: the totals, and blind runs reused from an earlier --json file."""

import json
import sys

import pytest


@pytest.fixture(scope="module")
def bench(load_tool):
    return load_tool("bench_missions")


def _outcome(
    seed: int, advised: bool, drop: bool, coverage: float, alarms=0, false=0, no_hazard=0
) -> dict:
    return {"seed": seed, "advised": advised, "drop_off": {"symptom": "slid"} if drop else None,
            "drop_off_after_detour": False, "coverage": coverage, "blocked": False, "detours": 0,
            "alarms": alarms, "false_alarms": false,
            "alarms_without_hazard": no_hazard}  # fmt: skip


def test_the_totals_count_drop_offs_coverage_and_false_alarms(bench):
    by = {
        (0, False): _outcome(0, False, True, 0.4),
        (0, True): _outcome(0, True, False, 0.9, alarms=2, false=1, no_hazard=1),
        (1, False): _outcome(1, False, False, 1.0),
        (1, True): _outcome(1, True, True, 0.3, alarms=2, false=0),
    }
    totals = bench._totals(by, [0, 1])
    assert totals["blind_drop_offs"] == 1 and totals["advised_drop_offs"] == 1
    assert totals["median_coverage_advised"] == pytest.approx(0.6)
    assert totals["false_alarm_share"] == 0.25
    assert totals["alarms_without_hazard"] == 1 and totals["alarms_without_hazard_share"] == 0.25


def test_an_alarm_where_the_blind_run_dropped_off_is_recounted_as_one_with_hazard(bench):
    from travmap.sim.hazards import hazard_mission

    (x0, y0), _ = hazard_mission(0).route_m
    blind = _outcome(0, False, True, 0.02)
    blind["drop_off"]["pose"] = [x0, y0 + 0.05, 1.57]  # just past the start
    advised = _outcome(0, True, False, 0.0, alarms=2, false=2, no_hazard=2)
    advised["alarm_records"] = [
        {"x_m": x0, "y_m": y0, "without_hazard": True},  # at the start: the fall is ahead
        {"x_m": x0, "y_m": y0 + 1.5, "without_hazard": True},  # far past it
    ]
    old = _outcome(1, True, False, 0.0, alarms=1, no_hazard=1)  # no records: kept as it was
    by = {(0, False): blind, (0, True): advised, (1, False): _outcome(1, False, True, 0.0),
          (1, True): old}  # fmt: skip
    from travmap.config import config_from_dict

    bench.recount_without_hazard(by, [0, 1], config_from_dict(bench.base_config()))
    assert advised["alarms_without_hazard"] == 1 and advised["alarms_without_hazard_judged"] == 2
    assert old["alarms_without_hazard"] == 1


def _blind_with_one_hazard(seed: int) -> dict:
    return {**_outcome(seed, False, False, 1.0), "hazard": ["lump", "pit"][seed]}


@pytest.mark.parametrize(
    "content, hazards, message",
    [("not json", 1, "not a bench_missions --json file"),
     (json.dumps({"outcomes": [_outcome(0, False, False, 1.0)]}), 1,
      "no blind run of mission(s) [1]"),
     (json.dumps({"outcomes": [_blind_with_one_hazard(0), _blind_with_one_hazard(1)]}), 2,
      "mission(s) [0, 1] ran with other hazards than --hazards 2 places"),
     (json.dumps({"outcomes": [{**_blind_with_one_hazard(0), "wall_width_m": 3.0},
                               _blind_with_one_hazard(1)]}), 1,
      "mission(s) [0] ran with other hazards than --hazards 1 places, or on walls of another "
      "width than --wall-width-m 2.0")],
)  # fmt: skip
def test_a_blind_from_file_that_cannot_serve_is_refused_by_name(
    bench, tmp_path, monkeypatch, capsys, content, hazards, message
):
    earlier = tmp_path / "earlier.json"
    earlier.write_text(content)
    argv = ["bench_missions", "--missions", "2", "--hazards", str(hazards)]
    monkeypatch.setattr(sys, "argv", argv + ["--blind-from", str(earlier)])
    assert bench.main() == 2
    err = capsys.readouterr().err
    assert str(earlier) in err and message in err


def test_a_set_override_reaches_every_run_and_a_bad_one_is_a_usage_error(
    bench, monkeypatch, capsys
):
    data = bench.base_config(["tracker.look_around=false", "tracker.retreat_m=0.2"])
    assert data["tracker"]["look_around"] is False and data["tracker"]["retreat_m"] == 0.2
    monkeypatch.setattr(sys, "argv", ["bench_missions", "--set", "tracker.no_such_key=1"])
    with pytest.raises(SystemExit) as exit_:
        bench.main()
    assert exit_.value.code == 2 and "no_such_key" in capsys.readouterr().err
    monkeypatch.setattr(sys, "argv", ["bench_missions", "--wall-width-m", "0.5"])
    with pytest.raises(SystemExit) as exit_:
        bench.main()
    assert exit_.value.code == 2 and "--wall-width-m must be at least 1.0 m, got 0.5" in (
        capsys.readouterr().err
    )


def test_a_run_that_raises_is_reported_by_name_and_the_others_are_kept(
    bench, tmp_path, monkeypatch, capsys
):
    import concurrent.futures

    import travmap.session.missions

    def broken(*args, **kwargs):
        raise ValueError("heights has no finite value")

    monkeypatch.setattr(travmap.session.missions, "run_hazard_mission", broken)
    failed = bench.run_one((3, True, str(tmp_path), [], 1, 2.0))
    assert failed["seed"] == 3 and failed["advised"] is True
    assert "ValueError: heights has no finite value" in failed["error"]

    def one_fails(task):
        seed, advised, *_ = task
        return failed if (seed, advised) == (3, True) else _outcome(seed, advised, False, 1.0)

    monkeypatch.setattr(bench, "run_one", one_fails)
    monkeypatch.setattr(bench, "ProcessPoolExecutor", concurrent.futures.ThreadPoolExecutor)
    out = tmp_path / "out.json"
    argv = ["bench_missions", "--missions", "2", "--first-seed", "2", "--json", str(out)]
    monkeypatch.setattr(sys, "argv", argv)
    assert bench.main() == 1
    err = capsys.readouterr().err
    assert "mission 3 advised FAILED: ValueError" in err
    kept = json.loads(out.read_text())["outcomes"]
    assert len(kept) == 4 and sum("error" in o for o in kept) == 1
