"""Moving users: the migration model, user traces from CSV, the mobility presets."""

import pytest
import torch

from rl_uav.errors import ConfigError
from rl_uav.physics import ScenarioConfig, make_scenario
from rl_uav.physics.scenario import read_trace_csv, write_trace_csv

HEADER = "x,y,priority,slot"
GOOD = [(100, 200, 1), (300, 400, 0)]  # two users


def trace_text(slots=3, rows=None, header=HEADER) -> str:
    rows = rows if rows is not None else [f"{x + 10 * t},{y},{p},{t}" for t in range(slots) for x, y, p in GOOD]
    return "\n".join([header, *rows]) + "\n"


def test_a_trace_round_trips_and_users_can_be_named_by_id(tmp_path):
    path = tmp_path / "t.csv"
    path.write_text(trace_text())
    xy, prio = read_trace_csv(path, 1000.0, 3)
    assert xy.shape == (3, 2, 2) and prio.tolist() == [True, False]
    assert xy[:, 0, 0].tolist() == [100.0, 110.0, 120.0]
    # with a user column, rows may come in any order within a slot
    named = tmp_path / "named.csv"
    named.write_text("user,x,y,priority,slot\nb,300,400,0,0\na,100,200,1,0\na,110,200,1,1\nb,300,400,0,1\n")
    xy2, prio2 = read_trace_csv(named, 1000.0, 2)
    assert xy2[1, 0].tolist() == [300.0, 400.0] and xy2[1, 1].tolist() == [110.0, 200.0] and prio2.tolist() == [False, True]
    sc = make_scenario(ScenarioConfig(num_users=30, mobility="random_waypoint", user_speed_mps=5.0, horizon=7, seed=4))
    write_trace_csv(sc, tmp_path / "w.csv")
    back = make_scenario(ScenarioConfig(layout="csv", mobility="trace", users_csv=str(tmp_path / "w.csv"), num_users=None, priority_ratio=None, horizon=7))
    assert torch.allclose(back.users, sc.users, atol=0.01) and torch.equal(back.priority, sc.priority)


BAD = {
    "a missing slot": (trace_text(rows=[f"{x},{y},{p},{t}" for t in (0, 2) for x, y, p in GOOD]), "no row with slot 1"),
    "a slot out of range": (trace_text(rows=["1,2,0,0", "1,2,0,0", "3,4,1,3"]), "line 4 of .*slot must be a whole number in \\[0, 2\\]"),
    "a fractional slot": (trace_text(rows=["1,2,0,0.5"]), "line 2 of .*slot must be a whole number"),
    "a user missing in a slot": (trace_text(rows=["1,2,0,0", "3,4,1,0", "1,2,0,1", "1,2,0,2", "3,4,1,2"]), "slot 1 of .*lines 4-4.*lacks user 1 of slot 0 \\(line 3\\)"),
    "a user too many in a slot": (trace_text(rows=["1,2,0,0", "1,2,0,1", "3,4,1,1", "1,2,0,2"]), "line 4 of .*user 1 of slot 1 is not in slot 0"),
    "a priority that changes": (trace_text(rows=["1,2,0,0", "1,2,1,1", "1,2,0,2"]), "line 3 of .*priority of user 0 is 1 in slot 1 but 0 in slot 0 \\(line 2\\)"),
    "a non-finite position": (trace_text(rows=["nan,2,0,0", "1,2,0,1", "1,2,0,2"]), "line 2 of .*x and y must be finite and in \\[0, 1000\\] m"),
    "a position outside the area": (trace_text(rows=["1,2,0,0", "1,2000,0,1", "1,2,0,2"]), "line 3 of .*x and y must be finite and in \\[0, 1000\\] m"),
    "a non-numeric priority": (trace_text(rows=["1,2,yes,0"]), "line 2 of .*numbers x,y and priority 0/1"),
    "no slot column": (trace_text(rows=["1,2,0"], header="x,y,priority"), "header line x,y,priority,slot; missing slot"),
    "a short row": (trace_text(rows=["1,2,0"]), "line 2 of .*exactly the header's 4 fields"),
    "a user twice in a slot": ("user,x,y,priority,slot\na,1,2,0,0\na,1,2,0,0\n", "line 3 of .*user 'a' is in slot 0 twice \\(also line 2\\)"),
}


@pytest.mark.parametrize("case", list(BAD))
def test_every_malformed_trace_is_one_line_naming_the_file_the_line_and_the_field(case, tmp_path):
    text, message = BAD[case]
    path = tmp_path / "trace.csv"
    path.write_text(text)
    with pytest.raises(ConfigError, match=message) as e:
        read_trace_csv(path, 1000.0, 3)
    msg = str(e.value)
    assert msg.startswith("scenario.users_csv ") and "trace.csv" in msg and "\n" not in msg


def test_a_malformed_trace_stops_the_train_command_before_anything_is_written(tmp_path, run):
    path = tmp_path / "trace.csv"
    path.write_text(trace_text(rows=["1,2,0,0", "1,2,1,1", "1,2,0,2"]))
    r = run("rl_uav.train", "+experiment=tracker", "scenario=trace", f"scenario.users_csv={path}", "scenario.horizon=3",
            f"hydra.run.dir={tmp_path / 'out'}", cwd=tmp_path)
    assert r.returncode == 2
    assert r.stderr.strip().splitlines()[-1].startswith("error: scenario.users_csv line 3 of") and "priority of user 0" in r.stderr
    assert not (tmp_path / "out" / "results.json").exists() and not (tmp_path / "out" / "checkpoints").exists()


def test_a_trace_is_refused_as_a_static_users_csv_and_trace_needs_a_csv_layout(tmp_path):
    path = tmp_path / "t.csv"
    path.write_text(trace_text())
    with pytest.raises(ConfigError, match="has a slot column: it is a trace"):
        make_scenario(ScenarioConfig(layout="csv", users_csv=str(path), num_users=None, priority_ratio=None))
    with pytest.raises(ConfigError, match="scenario.mobility trace reads .* set scenario.layout=csv"):
        make_scenario(ScenarioConfig(mobility="trace", users_csv=str(path)))


def test_migrating_crowds_walk_to_their_second_venue_at_walking_speed_and_back():
    cfg = ScenarioConfig(mobility="migration", venue_distance_m=400.0, user_speed_mps=1.4, slot_s=30.0, v_max_mps=5.0, seed=3)
    sc = make_scenario(cfg)
    users = sc.users  # [T, K, 2]
    step = (users[1:] - users[:-1]).norm(dim=-1)
    assert float(step.max()) <= 1.4 * 30.0 + 1e-3  # never faster than walking
    moved = (users - users[0]).norm(dim=-1).amax(0)  # how far each user ever gets from its start
    hot = round(cfg.hotspot_fraction * cfg.num_users)
    assert float(moved[hot:].max()) == 0.0  # users outside hotspots stay put
    assert float(moved[:hot].max()) > 300.0  # crowds go far (the venue may be pulled inside the area)
    assert torch.allclose(users[-1], users[0], atol=1e-4)  # and come back: the cycle closes
    with pytest.raises(ConfigError, match="scenario.user_speed_mps must be >= 3.2 m/s"):
        ScenarioConfig(mobility="migration", venue_distance_m=400.0, user_speed_mps=1.4).validate()  # 250 s cycle


@pytest.mark.parametrize("preset,mobility", [("paper_mobile", "hotspot_cycle"), ("walk", "random_waypoint"), ("vehicle", "random_waypoint"),
                                             ("migration", "migration")])
def test_mobility_presets_compose_into_moving_users(preset, mobility):
    from hydra import compose, initialize_config_module
    from omegaconf import OmegaConf

    from rl_uav.experiment.configs import register

    register()
    with initialize_config_module(config_module="rl_uav.conf", version_base="1.3"):
        cfg = compose("train", overrides=[f"scenario={preset}", "+experiment=tracker"])
    sc = make_scenario(OmegaConf.to_object(cfg.scenario))
    assert sc.cfg.mobility == mobility and sc.cfg.name == preset and sc.users.shape == (sc.cfg.horizon, 100, 2)
    assert sc.cfg.hop_m == 150.0  # every preset keeps the paper's hop
    assert float((sc.users - sc.users[0]).norm(dim=-1).max()) > 100.0  # and its users really move
