import os

# one thread per test process: the suite runs on two xdist workers, and torch's two
# threads per process on two cores make OpenMP threads wait on each other (measured:
# the channel ran about 70x slower); set before anything imports torch
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def cli_env() -> dict[str, str]:
    """The environment of a CLI run in the tests: Hydra's one-line errors, no warnings."""
    return dict(os.environ, HYDRA_FULL_ERROR="0", PYTHONWARNINGS="ignore")


def run_module(module: str, *args: str, cwd=None, timeout=300):
    """Run ``python -m module args`` and return the CompletedProcess (text): a new process,
    forked from one that has already imported torch and torchrl (``tests/cli_runner.py``)."""
    from tests import cli_runner

    return cli_runner.run_module(module, *args, cwd=cwd or ROOT, env=cli_env(), timeout=timeout)


@pytest.fixture
def run():
    return run_module


@pytest.fixture(scope="module")
def grid_task():
    """A tiny task for the deep learners: 30 users, 10 slots, the 100 m grid (M = 100, D = 9)."""
    from rl_uav.condensation import GraphConfig, condense
    from rl_uav.experiment.training import Task
    from rl_uav.physics import ChannelConfig, ScenarioConfig, make_scenario

    sc = make_scenario(ScenarioConfig(num_users=30, seed=2, horizon=10))
    ch = ChannelConfig(fading="none")
    graph, _ = condense(sc, ch, GraphConfig(name="grid", grid_spacing_m=100.0, cache_dir=None))
    return Task(sc, ch, graph)


def greedy_and_random_utility(task, learner, seed: int) -> tuple[float, float]:
    """Time-averaged utility of the learner's greedy policy and of 32 random legal walks from the same starts."""
    from rl_uav.experiment.configs import EvalConfig
    from rl_uav.experiment.evaluation import fixed_start, policy_evaluation
    from rl_uav.learners import RandomLegalPolicy

    ev = EvalConfig(fading_draws=1)
    greedy = policy_evaluation(task, learner, ev, seed)["time_avg"]["utility"]
    walk_env = task.env(32, seed=seed + 7, fixed_start=fixed_start(task, learner, ev, 32))
    walked = walk_env.rollout(task.scenario.cfg.horizon, policy=RandomLegalPolicy(seed), break_when_any_done=False)["next", "utility"]
    return greedy, float(walked.mean())


def assert_targets_stop_at_the_horizon(learner, stored, q, q_next, horizon: int, gamma: float) -> None:
    """A replay learner's loss on single stored transitions: the last slot's TD target is its
    reward alone, an inner slot's bootstraps (``q``: the taken moves' values, ``q_next``: the
    next states' greedy values, online = target network at initialisation)."""
    import pytest

    for t in (horizon - 1, 2):
        loss = float(learner.loss(stored[t:t + 1])["loss"])
        r = float(stored["next", "reward"][t])
        target = r if t == horizon - 1 else r + gamma * float(q_next[t])
        assert loss == pytest.approx((float(q[t]) - target) ** 2, rel=1e-4)
    assert abs(float(q_next[-1])) > 1e-3  # bootstrapping past the horizon would have changed the last target
