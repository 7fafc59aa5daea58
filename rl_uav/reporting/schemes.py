"""The named schemes of the comparison, and what the paper reports of them."""

# scheme id (conf/experiment/<id>.yaml) -> (the paper's row name, algo, graph name)
SCHEMES = {
    "ra_qagc": ("RA-QAGC", "iql", "ra_qagc"),
    "gc_kmeans": ("GC-km", "iql", "kmeans"),
    "kmeans": ("K-means", "static", "kmeans_static"),
    "gc_snrp": ("GC-SNRP", "iql", "snr"),
    "igcvis": ("iGCVis (GVis&Comm)", "gnn_ac", "grid"),
    "random": ("Random", "static", "random"),
    "jutap": ("JUTAP", "dqn", "grid"),
    "vdn": ("extra: VDN", "vdn", "grid"),
    "qmix": ("extra: QMIX", "vdn", "grid"),
    "vdn_id": ("extra: VDN with agent ids", "vdn", "grid"),
    "vdn_blind": ("extra: VDN without gain features", "vdn", "grid"),
    "mappo": ("extra: MAPPO (TorchRL's recipe)", "mappo", "grid"),
    "ippo": ("extra: IPPO (TorchRL's recipe)", "mappo", "grid"),
    "igcvis_generalist": ("extra: iGCVis, one policy for any layout", "gnn_ac", "grid"),
    "igcvis_id": ("extra: iGCVis with agent ids", "gnn_ac", "grid"),
    "igcvis_coverage": ("extra: iGCVis with coverage links", "gnn_ac", "grid"),
    "igcvis_generalist_coverage": ("extra: iGCVis with coverage links, one policy for any layout", "gnn_ac", "grid"),
    "igcvis_generalist_teacher": ("extra: iGCVis with coverage links, one policy for any layout, kickstarted from static_best", "gnn_ac", "grid"),
    "igcvis_generalist_deployment": ("extra: iGCVis with coverage links, one policy for any layout, kickstarted from static_best, picking the fleet's deployment pick by pick", "gnn_ac", "grid"),
    "optimal": ("extra: optimal static", "static", "optimal"),
    "static_ra_qagc": ("extra: static RA-QAGC", "static", "ra_qagc"),
    "iql_grid": ("extra: IQL on grid", "iql", "grid"),
    "igcvis_ra_qagc": ("extra: iGCVis on RA-QAGC", "gnn_ac", "ra_qagc"),
    # yardsticks that need no learning (rl_uav.planners), on the RA-QAGC graph by default
    "static_best": ("extra: static_best", "static_best", "ra_qagc"),
    "static_best_hold": ("extra: static_best held from slot 0", "static_best", "ra_qagc"),
    # it reads the users' future positions: an upper reference, not a deployable system
    "tracker": ("extra: tracker (clairvoyant)", "tracker", "ra_qagc"),
    # causal trackers: they forecast from the slots seen so far only (deployable)
    "tracker_hold": ("extra: tracker (causal, hold)", "tracker", "ra_qagc"),
    "tracker_velocity": ("extra: tracker (causal, velocity)", "tracker", "ra_qagc"),
    # the benchmark's zero: uniformly random legal moves (not the paper's random positions)
    "random_moves": ("extra: random legal moves", "random_moves", "ra_qagc"),
    "oracle": ("extra: oracle", "oracle", "ra_qagc"),
}
ORDER = list(SCHEMES)

# the paper's reported numbers (Section V), shown beside ours, never tuned to; the
# paper does not say whether they are final-slot or time-averaged, so both rows get them
PAPER = {
    "ra_qagc": {"total_mbps": 59.4, "priority_mbps": 23.9, "median_rate_priority_mbps": 0.85, "median_rate_normal_mbps": 0.55},
    "gc_kmeans": {"total_mbps": 51.7, "priority_mbps": 17.9},
    "kmeans": {"total_mbps": 45.2, "priority_mbps": 15.4},
    "gc_snrp": {"total_mbps": 37.8, "priority_mbps": 12.6},
    "igcvis": {"total_mbps": 36.7, "priority_mbps": 11.6},
    "random": {"total_mbps": 33.9, "priority_mbps": 9.7},
    "jutap": {"total_mbps": 28.2, "priority_mbps": 8.4},
}

# the paper's own setting (Section V; conf/scenario/paper.yaml and the channel defaults): its
# values are shown beside a row only when the row's runs are on it
PAPER_SETTING = {
    "scenario.name": "paper", "scenario.area_m": 1000.0, "scenario.num_uavs": 3, "scenario.num_users": 100,
    "scenario.priority_ratio": 0.3, "scenario.layout": "hotspots", "scenario.mobility": "static", "scenario.horizon": 50,
    "scenario.users_csv": None, "channel.alpha_ol": 0.9, "channel.interference": "inter_cell", "channel.fading": "rayleigh",
    "channel.bandwidth_mhz": 20.0, "channel.carrier_ghz": 2.0, "channel.path_loss_exponent": 2.5, "channel.w_pr": 4.0,
    "channel.w_nr": 1.0, "channel.sinr_th_db": -15.0, "channel.association": "average", "eval.policy": "greedy",
}


def is_paper_setting(config: dict) -> bool:
    """Whether a job's config (a ``.hydra/config.yaml``) is on the paper's own setting."""
    for dotted, want in PAPER_SETTING.items():
        node = config
        for part in dotted.split("."):
            node = node.get(part) if isinstance(node, dict) else None
        if node != want:
            return False
    return True


# the paper's pairwise conclusions (Section V): scheme a beats scheme b
PAPER_CLAIMS = [("ra_qagc", "gc_kmeans"), ("gc_kmeans", "kmeans"), ("kmeans", "gc_snrp"), ("gc_snrp", "random"),
                ("ra_qagc", "igcvis"), ("ra_qagc", "jutap")]


def named_scheme(results: dict) -> str:
    """The scheme a results.json belongs to: its ``+experiment`` name when the run used that
    scheme's algorithm and graph, ``<name>@<algo>@<graph>`` when an override changed either
    (``+experiment=ra_qagc graph=kmeans`` is not RA-QAGC), ``<algo>@<graph>`` without one;
    with ``/behaviour`` after it when the behaviour policy, not the greedy one, was scored."""
    scheme = results.get("scheme") or f"{results['algo']}@{results['graph']}"
    base = scheme.removesuffix(CITY_MAP)  # a planner given the city: its scheme's graph rule too
    if base in SCHEMES and (results.get("algo"), results.get("graph")) != SCHEMES[base][1:]:
        scheme = f"{scheme}@{results.get('algo')}@{results.get('graph')}"
    if results.get("eval_policy", "greedy") != "greedy":  # another policy of the same learner: its own row
        scheme += BEHAVIOUR
    return scheme


#: the suffix of a planner's scheme given the true city (``algo.channel_model=city``)
CITY_MAP = "+city_map"
#: the suffix of a scheme scored with ``eval.policy=behaviour``
BEHAVIOUR = "/behaviour"


def scheme_rank(scheme: str, order: list[str] = ORDER) -> int:
    """Where a scheme sorts in ``order``: a behaviour-policy row at its greedy one's place
    (ties broken by name put it right after), unknown schemes last."""
    base = scheme.removesuffix(BEHAVIOUR)
    return order.index(base) if base in order else len(order)
