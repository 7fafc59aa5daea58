"""Scenarios, metrics, config validation and the evaluate command."""

import json

import pytest
import torch

from rl_uav.errors import ConfigError
from rl_uav.physics import ChannelConfig, ScenarioConfig, make_scenario, uplink_rates
from rl_uav.physics.metrics import jain_fairness


def test_paper_scenario_is_seeded_and_has_the_priority_ratio():
    a, b = make_scenario(ScenarioConfig(seed=3)), make_scenario(ScenarioConfig(seed=3))
    c = make_scenario(ScenarioConfig(seed=4))
    assert torch.equal(a.users, b.users) and torch.equal(a.priority, b.priority)
    assert not torch.equal(a.users, c.users)
    assert a.users.shape == (1, 100, 2) and int(a.priority.sum()) == 30
    assert (a.users >= 0).all() and (a.users <= 1000).all()


def test_hotspots_are_denser_than_uniform():
    def mean_nn(layout):
        u = make_scenario(ScenarioConfig(layout=layout, seed=1)).users[0]
        d = torch.cdist(u, u) + torch.eye(len(u)) * 1e9
        return d.min(1).values.median()

    assert mean_nn("hotspots") < 0.7 * mean_nn("uniform")


@pytest.mark.parametrize("mobility", ["random_waypoint", "hotspot_cycle"])
def test_mobility_moves_users_within_the_area(mobility):
    cfg = ScenarioConfig(mobility=mobility, horizon=20, seed=2)
    s = make_scenario(cfg)
    assert s.users.shape == (20, 100, 2)
    assert (s.users >= 0).all() and (s.users <= 1000).all()
    step = (s.users[1:] - s.users[:-1]).norm(dim=-1)
    assert step.max() > 0
    if mobility == "random_waypoint":
        assert step.max() <= cfg.user_speed_mps * cfg.slot_s + 1e-3
    else:  # a closed loop: one more step from the last snapshot returns near the first
        ring_step = 2 * cfg.cycle_radius_m * torch.sin(torch.tensor(torch.pi / cfg.horizon))
        assert step.max() <= ring_step + 1e-3


def test_csv_layout_keeps_row_order_and_priority(tmp_path):
    p = tmp_path / "u.csv"
    p.write_text("x,y,priority\n10,20,1\n500,500,0\n990,5,1\n")
    s = make_scenario(ScenarioConfig(layout="csv", users_csv=str(p), num_users=None, priority_ratio=None))
    assert s.users[0].tolist() == [[10, 20], [500, 500], [990, 5]]
    assert s.priority.tolist() == [True, False, True]
    # values that agree with the file are accepted; values that do not are refused, not ignored
    assert make_scenario(ScenarioConfig(layout="csv", users_csv=str(p), num_users=3, priority_ratio=0.67)).num_users == 3
    with pytest.raises(ConfigError, match=r"scenario.num_users is 100 but .* holds 3 users: set scenario.num_users=3 or null"):
        make_scenario(ScenarioConfig(layout="csv", users_csv=str(p), priority_ratio=None))
    with pytest.raises(ConfigError, match=r"scenario.priority_ratio is 0.3 but .* marks 2 of 3 users as priority"):
        make_scenario(ScenarioConfig(layout="csv", users_csv=str(p), num_users=None))
    with pytest.raises(ConfigError, match=r"scenario.mobility hotspot_cycle moves generated hotspots"):
        ScenarioConfig(layout="csv", users_csv=str(p), mobility="hotspot_cycle").validate()
    walk = make_scenario(ScenarioConfig(layout="csv", users_csv=str(p), num_users=None, priority_ratio=None, mobility="random_waypoint", horizon=4))
    assert walk.users.shape == (4, 3, 2) and not torch.equal(walk.users[0], walk.users[-1])


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(num_users=-3), "scenario.num_users"),
        (dict(priority_ratio=1.5), "scenario.priority_ratio"),
        (dict(layout="grid"), "scenario.layout"),
        (dict(mobility="teleport"), "scenario.mobility"),
        (dict(layout="csv"), "scenario.users_csv"),
        (dict(v_max_mps=0.0), "scenario.v_max_mps"),
    ],
)
def test_scenario_rejects_nonsense(kwargs, field):
    with pytest.raises(ConfigError) as e:
        ScenarioConfig(**kwargs).validate()
    assert str(e.value).startswith(field) and "\n" not in str(e.value)


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(alpha_ol=1.2), "channel.alpha_ol"),
        (dict(fading="rician"), "channel.fading"),
        (dict(interference="some"), "channel.interference"),
        (dict(los="rural"), "channel.los"),
        (dict(los="custom"), "channel.los"),
    ],
)
def test_channel_rejects_nonsense(kwargs, field):
    with pytest.raises(ConfigError) as e:
        ChannelConfig(**kwargs).validate()
    assert str(e.value).startswith(field)


def test_csv_missing_column_is_one_line(tmp_path):
    p = tmp_path / "bad.csv"
    p.write_text("x,y\n1,2\n")
    with pytest.raises(ConfigError, match=r"scenario.users_csv must start with a header line x,y,priority; missing priority"):
        make_scenario(ScenarioConfig(layout="csv", users_csv=str(p)))


def test_jain_bounds():
    assert float(jain_fairness(torch.ones(10))) == pytest.approx(1.0)
    assert float(jain_fairness(torch.tensor([1.0, 0, 0, 0]))) == pytest.approx(0.25)


def test_evaluate_command_matches_the_library_in_csv_order(tmp_path, run):
    p = tmp_path / "users.csv"
    g = torch.Generator().manual_seed(5)
    xy = (torch.rand(12, 2, generator=g) * 1000).round()
    prio = torch.arange(12) % 3 == 0
    p.write_text("x,y,priority\n" + "".join(f"{x:.0f},{y:.0f},{int(q)}\n" for (x, y), q in zip(xy.tolist(), prio.tolist())))
    pos = [[250, 250], [750, 250], [500, 750]]
    r = run("rl_uav.evaluate", "scenario=csv", f"scenario.users_csv={p}", "channel.fading=none", f"positions={pos}".replace(" ", ""), cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert list(out) == ["total_mbps", "priority_mbps", "per_user_mbps", "outage_fraction", "jain", "utility"]
    expect = uplink_rates(torch.tensor(pos, dtype=torch.float32), xy, 100.0, ChannelConfig(fading="none")).rate_bps * 1e-6
    assert out["per_user_mbps"] == pytest.approx(expect.tolist(), rel=1e-5)
    assert out["total_mbps"] == pytest.approx(float(expect.sum()), rel=1e-5)
    assert out["priority_mbps"] == pytest.approx(float(expect[prio].sum()), rel=1e-5)
    assert out["utility"] == pytest.approx(float(4 * expect[prio].sum() + expect[~prio].sum()), rel=1e-5)


@pytest.mark.parametrize(
    "override, message",
    [
        ("scenario.num_users=-3", "error: scenario.num_users must be in [1, 1000000], got -3"),
        ("scenario.priority_ratio=1.5", "error: scenario.priority_ratio must be in [0, 1], got 1.5"),
        ("scenario.layout=mesh", "error: scenario.layout must be one of hotspots, uniform, csv, got 'mesh'"),
        ("positions=[[1,2]]", "error: positions must hold scenario.num_uavs=3 pairs [x, y]"),
    ],
)
def test_evaluate_command_one_line_errors(override, message, run, tmp_path):
    r = run("rl_uav.evaluate", override, cwd=tmp_path)
    assert r.returncode == 2
    assert r.stderr.strip().startswith(message) and len(r.stderr.strip().splitlines()) == 1
    assert "Traceback" not in r.stderr


def test_evaluate_with_fading_averages_draws_reproducibly(run, tmp_path):
    a = json.loads(run("rl_uav.evaluate", "eval.fading_draws=8", "seed=1", cwd=tmp_path).stdout)
    b = json.loads(run("rl_uav.evaluate", "eval.fading_draws=8", "seed=1", cwd=tmp_path).stdout)
    c = json.loads(run("rl_uav.evaluate", "eval.fading_draws=8", "seed=2", cwd=tmp_path).stdout)
    assert a == b and a["total_mbps"] != c["total_mbps"]


@pytest.mark.parametrize(
    "content, message",
    [
        ("x,y,priority\n10,20,1.7\n", "error: scenario.users_csv line 2 of {p}: priority must be 0 or 1, got '1.7'"),
        ("x,y,priority\n10,20,inf\n", "error: scenario.users_csv line 2 of {p}: priority must be 0 or 1, got 'inf'"),
        ("x,y,priority\ninf,20,1\n", "error: scenario.users_csv line 2 of {p}: x and y must be finite and in [0, 1000] m"),
        ("x,y,priority\n10,2000,0\n", "error: scenario.users_csv line 2 of {p}: x and y must be finite and in [0, 1000] m"),
        ("x,y,priority\n10,abc,0\n", "error: scenario.users_csv line 2 of {p} must hold numbers x,y and priority 0/1"),
        ("x,y,priority\n10,20\n", "error: scenario.users_csv line 2 of {p} must hold exactly the header's 3 fields"),
        ("x,y,priority\n", "error: scenario.users_csv must hold at least one user row after the header"),
        ("10,20,1\n", "error: scenario.users_csv must start with a header line x,y,priority"),
        ("", "error: scenario.users_csv must start with a header line x,y,priority"),
    ],
)
def test_bad_users_csv_at_the_command_line_is_one_line(content, message, run, tmp_path):
    p = tmp_path / "users.csv"
    p.write_text(content)
    r = run("rl_uav.evaluate", "scenario=csv", f"scenario.users_csv={p}", cwd=tmp_path)
    assert r.returncode == 2, r.stderr
    assert r.stderr.strip().startswith(message.format(p=p)) and len(r.stderr.strip().splitlines()) == 1


def test_hydra_composition_errors_are_one_line(run, tmp_path):
    r = run("rl_uav.evaluate", "channel=nosuch", cwd=tmp_path)
    assert r.returncode == 2
    assert r.stderr.strip().splitlines() == ["error: channel=nosuch: channel has no option 'nosuch'; choose one of city, default"]
    r = run("rl_uav.evaluate", "channel.nosuch=1", cwd=tmp_path)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: channel.nosuch=1: channel has no key 'nosuch'; its keys are carrier_ghz, ")


@pytest.mark.parametrize("value", [float("nan"), float("inf"), float("-inf")])
def test_non_finite_numbers_are_refused_even_where_a_side_is_open_ended(value):
    from rl_uav.errors import check_range

    with pytest.raises(ConfigError, match="scenario.area_m must be a finite number"):
        check_range("scenario.area_m", value, 0, None, lo_open=True)
    with pytest.raises(ConfigError, match="channel.alpha_ol must be a finite number"):
        check_range("channel.alpha_ol", value, 0, 1)
