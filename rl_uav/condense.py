"""``python -m rl_uav.condense graph=ra_qagc``: stage 1 alone.

Writes into Hydra's output dir: ``graph.safetensors``, ``summary.json`` and
``deployment.png`` (the Fig. 2-style map).
"""

from __future__ import annotations

if __name__ == "__main__":  # before torch loads: the thread policy, and a bad group choice answered in seconds
    from rl_uav.experiment.preflight import preflight

    preflight("condense")

import json
import logging
from pathlib import Path

from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from rl_uav.condensation import condense
from rl_uav.errors import check_seed
from rl_uav.experiment.cli import hydra_app, typed
from rl_uav.experiment.configs import register
from rl_uav.experiment.results import write_json_atomic
from rl_uav.experiment.stage1 import summarise
from rl_uav.reporting import figures
from rl_uav.physics import make_scenario

register()
log = logging.getLogger("rl_uav.condense")


@hydra_app("condense")
def main(cfg: DictConfig) -> None:
    scenario = make_scenario(typed(cfg.scenario, "scenario"))
    channel = typed(cfg.channel, "channel")
    graph_cfg = typed(cfg.graph, "graph", num_uavs=scenario.cfg.num_uavs)
    ev = typed(cfg.eval, "eval")
    seed = check_seed(cfg.seed)
    out = Path(HydraConfig.get().runtime.output_dir)
    graph, ctx = condense(scenario, channel, graph_cfg)
    graph.save(out / "graph.safetensors")
    summary = summarise(graph, ctx, scenario, channel, ev, seed)
    write_json_atomic(out / "summary.json", summary)
    dep = None if graph.deployment is None else graph.waypoints[graph.deployment]
    figures.save(figures.graph_map(graph, scenario, dep, f"{graph_cfg.name}: M={graph.num_waypoints}"), out / "deployment.png")
    log.info("%s: M=%d, edges=%d, bridging=%d, J=%s, J_opt=%s, gap=%s%%", graph_cfg.name, summary["M"], summary["num_edges"],
             summary["bridging_added"], summary["energy"], summary["optimal_energy"], summary["gap_percent"])
    print(json.dumps({k: summary[k] for k in ("M", "energy", "optimal_energy", "gap_percent")}))
    print(f"written to {out}")


if __name__ == "__main__":
    main()
