"""Every scheme at a fleet of 10: it runs end to end, or it refuses in one line."""

import json
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# 10 UAVs over few users and waypoints, a short horizon and budget: what is checked is that each
# scheme's whole pipeline (stage 1, training, evaluation, results) takes N = 10, not how well
TINY_10 = [
    "scenario.num_uavs=10", "scenario.num_users=60", "scenario.horizon=5", "graph.n0=400", "graph.n_cand=60", "graph.m=40",
    "graph.i_max=100", "graph.chains=4", "graph.cache_dir=null", "eval.fading_draws=2", "eval.starts=2", "train.episodes=8",
    "train.num_envs=4", "logger.figures=false", "train.progress=false",
]
# the schemes whose search is exponential in N, with the one line each answers
REFUSED = {
    "jutap": "error: algo.max_joint_actions is 4096, but this graph's joint action space is D^N = ",  # the joint DQN: D^10 actions
    "optimal": "error: graph.exhaustive_limit is 2e+07, but the exhaustive search over C(60, 10) = 7.54e+10 deployments exceeds it",
}


def test_every_scheme_runs_ten_uavs_or_refuses_in_one_line(tmp_path, run):
    schemes = sorted(p.stem for p in (ROOT / "conf" / "experiment").glob("*.yaml"))
    running = [s for s in schemes if s not in REFUSED]
    r = run("rl_uav.train", "-m", f"+experiment={','.join(running)}", *TINY_10, f"hydra.sweep.dir={tmp_path / 'sweep'}",
            "hydra.sweep.subdir=${scheme}", cwd=tmp_path, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    for scheme in running:
        res = json.loads((tmp_path / "sweep" / scheme / "results.json").read_text())
        assert res["scheme"] == scheme and len(res["trajectory"][0]) == 10  # ten UAVs flown and scored
        assert res["time_avg"]["total_mbps"] > 0
    for scheme, line in REFUSED.items():
        r = run("rl_uav.train", f"+experiment={scheme}", *TINY_10, f"hydra.run.dir={tmp_path / scheme}", cwd=tmp_path)
        assert r.returncode == 2 and r.stderr.strip().startswith(line) and "\n" not in r.stderr.strip(), r.stderr[-2000:]
        assert not (tmp_path / scheme / "results.json").exists()
