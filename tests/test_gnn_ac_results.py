"""gnn_ac's results are those of the code before its refactor into a per-layout baseline
(``rl_uav.learners.gnn_ac``) and the generalist (``rl_uav.learners.generalist``).

``tests/data/gnn_ac_results.json`` holds the metrics of short runs of the kept
configurations, written by ``python -m tests.test_gnn_ac_results`` (this file's main) on
commit ad066af, before the refactor; every run here must give the same numbers. The cases
are the kept experiment configs on a tiny scenario, with small networks, and options that
make one run exercise the teacher, its extra passes, the map and the replay.
"""

import json
import sys
import tempfile
from pathlib import Path

import pytest

from tests.conftest import ROOT, run_module

FIXTURE = ROOT / "tests" / "data" / "gnn_ac_results.json"
TINY = ["scenario.num_users=30", "scenario.horizon=10", "algo.hidden=8", "algo.minibatch_size=40", "train.episodes=16", "train.num_envs=4",
        "eval.fading_draws=2", "eval.starts=2", "logger.figures=false", "train.progress=false"]
CASES = {
    "igcvis": ["+experiment=igcvis"],
    "igcvis_coverage_id": ["+experiment=igcvis_coverage", "algo.agent_id=true"],
    # the generalist's teacher on moves, with its cross-entropy passes and the map in the actor
    "igcvis_generalist_teacher": ["+experiment=igcvis_generalist_teacher", "algo.global_view=true", "algo.teacher_epochs=1"],
    # the deployment action, teacher-forced on replayed layouts
    "igcvis_generalist_deployment": ["+experiment=igcvis_generalist_deployment", "algo.deployment_layers=1", "algo.teacher_epochs=2",
                                     "algo.teacher_replay=16", "algo.teacher_replay_batch=4"],
}
#: what a run's results.json holds of its numbers (config_sha256 names the config, train_seconds the machine)
METRICS = ("episodes", "time_avg", "final", "per_slot_total_mbps", "per_slot_utility", "trajectory")


def flat(x, path: str = "") -> dict[str, float]:
    """Every number of a results.json part by its path (``pytest.approx`` takes no nesting)."""
    if isinstance(x, dict):
        return {k: v for key, value in x.items() for k, v in flat(value, f"{path}/{key}").items()}
    if isinstance(x, list):
        return {k: v for i, value in enumerate(x) for k, v in flat(value, f"{path}/{i}").items()}
    return {path: x}


def metrics_of(case: str, out: Path) -> dict:
    r = run_module("rl_uav.train", *CASES[case], *TINY, f"hydra.run.dir={out}", cwd=out.parent)
    assert r.returncode == 0, r.stderr[-3000:]
    results = json.loads((out / "results.json").read_text())
    return {k: results[k] for k in METRICS}


@pytest.mark.parametrize("case", list(CASES))
def test_a_kept_gnn_ac_configuration_gives_the_results_it_gave_before_the_refactor(tmp_path, case):
    expected = json.loads(FIXTURE.read_text())[case]
    # another CPU's vector width rounds float32 sums differently: a relative 1e-5 (an AVX-512
    # machine differs from the fixture's by up to 2.4e-6 in 3 of its 124 numbers)
    got = flat(metrics_of(case, tmp_path / "run"))
    assert got.keys() == flat(expected).keys()
    assert got == pytest.approx(flat(expected), rel=1e-5, abs=1e-9), case


if __name__ == "__main__":  # writes the fixture (on the pre-refactor commit: see the docstring)
    with tempfile.TemporaryDirectory() as tmp:
        fixture = {case: metrics_of(case, Path(tmp) / case) for case in CASES}
    FIXTURE.write_text(json.dumps(fixture, indent=1) + "\n")
    print(f"wrote {FIXTURE} ({', '.join(fixture)})", file=sys.stderr)
