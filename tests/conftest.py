import os

# one thread per test process: the suite runs on two xdist workers, and torch's two
# threads per process on two cores make OpenMP threads wait on each other (measured:
# the channel ran about 70x slower); set before anything imports torch
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

# The slow tier (`python -m pytest -m slow`; the default run deselects it): long end-to-end
# runs, the learning and probe studies, and the repeats of a check the default tier already
# makes once (another seed, algorithm or launcher). Each entry is a test's name, or its name
# with one parametrisation's id; the default tier keeps at least one case of every test
# family, so it still covers every module. One list, so the tiers are read in one place.
SLOW = (
    "test_wheel_in_a_fresh_venv_runs_from_an_empty_folder",  # builds a wheel and a venv
    "test_dqn_learns_beyond_a_random_policy_on_a_tiny_scenario[1]",
    "test_dqn_learns_beyond_a_random_policy_on_a_tiny_scenario[2]",
    "test_gnn_ac_learns_beyond_a_random_policy_on_a_tiny_scenario[1]",
    "test_gnn_ac_learns_beyond_a_random_policy_on_a_tiny_scenario[2]",
    "test_single_uav_iql_ends_on_the_best_waypoint[1]",
    "test_single_uav_iql_ends_on_the_best_waypoint[2]",
    "test_the_deployment_actor_learns_the_teachers_deployment",
    "test_resume_after_a_stop_equals_an_uninterrupted_run[vdn_resample]",
    "test_resume_after_a_stop_equals_an_uninterrupted_run[gnn_ac_teacher]",
    "test_resume_after_a_stop_equals_an_uninterrupted_run[gnn_ac_map]",
    "test_resume_after_a_stop_equals_an_uninterrupted_run[gnn_ac_deployment]",
    "test_sigkill_after_a_checkpoint_then_resume_equals_uninterrupted[iql_moving]",
    "test_sigkill_after_a_checkpoint_then_resume_equals_uninterrupted[vdn]",
    "test_signal_stops_at_an_episode_boundary_and_resume_equals_uninterrupted[15-143]",
    "test_two_schemes_by_two_seeds_under_a_launcher_end_with_a_report[slurm_local]",
    "test_a_part_that_sets_algo_keys_over_several_schemes_runs[scale20_iql]",
    "test_yardsticks_run_as_named_schemes_and_report_beside_the_learners",
    "test_the_cloning_probe_lowers_the_teachers_cross_entropy_on_its_training_states",
    "test_the_deployment_probe_learns_the_teachers_deployments_and_flies_them",
    # the rebuilds of every committed table, docs region and leaderboard from the records
    # (minutes each: the bootstraps of every row); CI also runs them as commands
    # (report --check, leaderboard --check, docs tables --check)
    "test_the_committed_leaderboard_regenerates_from_its_runs_without_a_difference",
    "test_every_generated_region_of_the_readme_and_the_docs_is_current",
    "test_every_committed_table_equals_its_rebuild_from_the_committed_records",
    "test_the_readme_region_gets_the_generated_aggregate_table_and_the_rest_is_kept",
)


def pytest_collection_modifyitems(config, items):
    slow = set(SLOW)
    for item in items:
        if item.name in slow or item.originalname in slow:
            item.add_marker(pytest.mark.slow)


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
