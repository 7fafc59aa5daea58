"""Stage 1 as the apps run it: condense (or reuse a cached graph) and summarise."""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import asdict
from pathlib import Path

from rl_uav.condensation import GraphConfig, WaypointGraph, condense
from rl_uav.condensation.condensers import CONDENSER_VERSION, CondenseContext
from rl_uav.experiment.configs import EvalConfig
from rl_uav.experiment.evaluation import evaluate_deployment
from rl_uav.physics import ChannelConfig, Scenario
from rl_uav.physics.metrics import to_jsonable


def cache_key(scenario: Scenario, channel: ChannelConfig, cfg: GraphConfig) -> str:
    """Hash of everything a graph depends on (not where it is cached)."""
    g = {k: v for k, v in asdict(cfg).items() if k not in ("cache_dir", "compute_optimum", "exhaustive_chunk")}
    blob = json.dumps(
        {"scenario": asdict(scenario.cfg), "channel": channel.graph_key(), "graph": g, "version": CONDENSER_VERSION}, sort_keys=True
    )
    if scenario.cfg.users_csv:  # a CSV's content, not only its name
        blob += hashlib.sha256(Path(scenario.cfg.users_csv).read_bytes()).hexdigest()
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def graph_for(scenario: Scenario, channel: ChannelConfig, cfg: GraphConfig, log=print) -> WaypointGraph:
    """The graph of this config: loaded from ``cfg.cache_dir`` when made before."""
    cfg.validate(scenario.cfg.num_uavs)
    path = Path(cfg.cache_dir) / f"{cfg.name}-{cache_key(scenario, channel, cfg)}.safetensors" if cfg.cache_dir else None
    if path is not None and path.is_file():
        log(f"stage 1: reusing {path}")
        return WaypointGraph.load(path)
    graph, _ = condense(scenario, channel, cfg)
    if path is not None:
        graph.save(path)
        log(f"stage 1: {cfg.name} graph saved to {path}")
    return graph


def summarise(graph: WaypointGraph, ctx: CondenseContext | None, scenario: Scenario, channel: ChannelConfig, ev: EvalConfig, seed: int) -> dict:
    """summary.json of a condense run."""
    out = {
        "condenser": graph.meta.get("condenser"),
        "M": graph.num_waypoints,
        "num_edges": graph.num_edges,
        "max_degree": graph.max_degree,
        "components": graph.meta["components"],
        "components_before_repair": graph.meta["components_before_repair"],
        "bridging_added": graph.meta["bridging_added"],
        "deployment": None,
        "positions": None,
        "metrics": None,
        "energy": graph.meta.get("energy"),
        "optimal_energy": None,
        "gap_percent": None,
    }
    for k in ("accepted", "uphill_accepted", "tunnelled", "final_temperature", "iterations", "chains"):
        if k in graph.meta:
            out.setdefault("annealing", {})[k] = graph.meta[k]
    if "annealing" in out:
        # how the uphill moves got in: exp(-dJ/T) (Metropolis) or the p_tunnel T/T0 floor.
        # With J in Mbps (dJ of tens) and T0 = 1, nearly all come from the floor.
        a = out["annealing"]
        a["uphill_by_metropolis"] = a["uphill_accepted"] - a["tunnelled"]
        a["uphill_by_tunnelling_fraction"] = a["tunnelled"] / a["uphill_accepted"] if a["uphill_accepted"] else 0.0
    if graph.deployment is not None:
        xy = graph.waypoints[graph.deployment]
        out["deployment"] = graph.deployment.tolist()
        out["positions"] = xy.tolist()
        out["metrics"] = to_jsonable(evaluate_deployment(xy, scenario, channel, ev.fading_draws, seed))
    if ctx is not None and ctx.cfg.compute_optimum:
        _, j_opt, _ = ctx.optimum()
        out["optimal_energy"] = j_opt
        if out["energy"] is not None:
            out["gap_percent"] = gap_percent(out["energy"], j_opt)
    return out


def gap_percent(energy: float, optimal: float) -> float:
    """How far J is above the optimum, in % of |J_opt| (J is negative: lower is better)."""
    return 100.0 * (energy - optimal) / abs(optimal) if optimal != 0 else math.nan
