"""Evaluation: fixed deployments on a scenario, and rollouts of a learner's greedy (or behaviour) policy."""

from __future__ import annotations

import torch

from rl_uav.errors import ConfigError
from rl_uav.physics import ChannelConfig, Scenario, rayleigh_fading, tier_weights, uplink_metrics, uplink_rates
from rl_uav.physics.channel import city_of
from rl_uav.physics.metrics import jain_fairness, mean_over, to_jsonable


def check_positions(positions, scenario: Scenario, field: str = "positions") -> torch.Tensor:
    """Validate a user-given deployment: num_uavs rows of [x, y] inside the area."""
    cfg = scenario.cfg
    try:
        xy = torch.as_tensor(positions, dtype=torch.float32)
    except (TypeError, ValueError):
        raise ConfigError(field, "must be a list of [x, y] pairs in metres", positions) from None
    if xy.dim() != 2 or xy.shape[-1] != 2 or xy.shape[0] != cfg.num_uavs:
        raise ConfigError(field, f"must hold scenario.num_uavs={cfg.num_uavs} pairs [x, y]", positions)
    if not torch.isfinite(xy).all() or (xy < 0).any() or (xy > cfg.area_m).any():
        raise ConfigError(field, f"coordinates must be finite and in [0, {cfg.area_m:g}] m", positions)
    return xy


def evaluate_deployment(
    xy: torch.Tensor, scenario: Scenario, channel: ChannelConfig, fading_draws: int, seed: int
) -> dict[str, torch.Tensor]:
    """Metrics of UAVs held at ``xy`` ``[N, 2]``, averaged over user snapshots and fading draws.

    With ``channel.fading == "none"`` the mean channel is evaluated once.
    """
    users = scenario.users  # [S, K, 2]
    draws = 1 if channel.fading == "none" else fading_draws
    uav = xy.expand(draws, users.shape[0], *xy.shape)  # [D, S, N, 2]
    fading = None
    if channel.fading != "none":
        g = torch.Generator().manual_seed(int(seed))
        fading = rayleigh_fading((draws, users.shape[0], xy.shape[0], users.shape[1]), g)
    up = uplink_rates(uav, users, scenario.cfg.altitude_m, channel, fading, city_of(channel, scenario))  # the true city, if any
    m = uplink_metrics(up.rate_bps, up.outage, scenario.priority, tier_weights(scenario.priority, channel))
    return mean_over(m, (0, 1))


def eval_rollouts(task, ev) -> int:
    """How many greedy rollouts: one per fading draw, and at least one per start."""
    draws = 1 if task.channel.fading == "none" else ev.fading_draws
    return max(draws, ev.starts)


def fixed_start(task, learner, ev, rollouts: int | None = None) -> torch.Tensor:
    """Where greedy evaluation starts: the learner's choice ``[N]``, else ``eval.starts``
    deployments of N distinct waypoints drawn from ``eval.start_seed``, cycled over the
    rollouts ``[rollouts, N]``. The starts depend on the graph and the seed only, so every
    scheme on one graph is scored from the same places."""
    start = learner.eval_start()
    if start is not None:
        return start
    rollouts = eval_rollouts(task, ev) if rollouts is None else rollouts
    g = torch.Generator().manual_seed(int(ev.start_seed))
    m, n = task.graph.num_waypoints, task.scenario.cfg.num_uavs
    starts = torch.rand(ev.starts, m, generator=g).argsort(-1)[:, :n]  # [S, N]
    return starts[torch.arange(rollouts) % ev.starts]


#: what evaluation reads of a rollout: the slot metrics and where the UAVs are
EVAL_KEYS = [("agents", "waypoint"), ("next", "agents", "waypoint"), ("next", "total_mbps"), ("next", "priority_mbps"),
             ("next", "outage_fraction"), ("next", "utility"), ("next", "per_user_mbps")]


def lean_rollout(env, policy, steps: int, keys=EVAL_KEYS):
    """``env.rollout(steps, policy, break_when_any_done=False)`` keeping only ``keys`` of each slot.

    The same calls in the same order as TorchRL's rollout (reset, then per slot the policy
    and ``step_and_maybe_reset``, a plain ``step`` on the last), so the same random draws
    and the same values; but the observations are dropped slot by slot instead of stacked.
    A learner that sees the users observes [R, N, D, K] gains per slot: at N = 20 and
    K = 2000 a full rollout of 32 draws over 50 slots held about 5 GB, twice that while
    it was stacked."""
    td = env.reset()
    kept = []
    for t in range(steps):
        td.update(policy(td))
        if t == steps - 1:
            stepped = env.step(td)
        else:
            stepped, td = env.step_and_maybe_reset(td)
        kept.append(stepped.select(*keys))
    return torch.stack(kept, len(env.batch_size))


@torch.no_grad()
def policy_evaluation(task, learner, ev, seed: int) -> dict:
    """Rollouts of the greedy policy (or, with ``eval.policy=behaviour``, of the behaviour
    policy) from the fixed starts, one per fading draw: time-averaged and final-slot metrics."""
    rollouts = eval_rollouts(task, ev)
    # the observations the learner needs; the global reward (metrics come from the info keys); no teacher
    options = {k: v for k, v in learner.env_options().items() if k not in ("reward", "reward_channel", "teacher")}
    env = task.env(rollouts, seed=seed + 1_000_003, fixed_start=fixed_start(task, learner, ev, rollouts), **options)
    if ev.policy == "greedy":
        td = lean_rollout(env, learner.as_module(explore=False), env.horizon)
    else:  # sampled moves (as the collector samples them in training), from a stream of their own
        from torchrl.envs.utils import ExplorationType, set_exploration_type

        with torch.random.fork_rng(devices=[]), set_exploration_type(ExplorationType.RANDOM):
            torch.manual_seed(seed + 2_000_003)  # seeded by the run; the process's stream is left as it was
            td = lean_rollout(env, learner.as_module(explore=True), env.horizon)
    nxt = td.get("next")
    per_user = nxt.get("per_user_mbps")  # [D, T, K]
    per_slot = {k: nxt.get(k).squeeze(-1) for k in ("total_mbps", "priority_mbps", "outage_fraction", "utility")}
    per_slot["jain"] = jain_fairness(per_user)
    per_slot["per_user_mbps"] = per_user

    def reduce(dims):
        return to_jsonable({k: v.float().mean(dims) for k, v in per_slot.items()})

    waypoints = torch.cat([td.get(("agents", "waypoint"))[:, :1], nxt.get(("agents", "waypoint"))], 1)  # [D, T+1, N]
    final = {k: v[:, -1] for k, v in per_slot.items()}
    return {
        "time_avg": reduce((0, 1)),
        "final": to_jsonable({k: v.float().mean(0) for k, v in final.items()}),
        "per_slot_total_mbps": per_slot["total_mbps"].mean(0).tolist(),
        "per_slot_utility": per_slot["utility"].mean(0).tolist(),
        "trajectory": waypoints[0].tolist(),  # waypoint ids of rollout 0 (the first start), [T+1, N]
    }
