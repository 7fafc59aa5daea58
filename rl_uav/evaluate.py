"""``python -m rl_uav.evaluate``: metrics of one given deployment, as one JSON object.

    python -m rl_uav.evaluate scenario.layout=csv scenario.users_csv=users.csv \
        channel.fading=none 'positions=[[250,250],[750,250],[500,750]]'
"""

from __future__ import annotations

if __name__ == "__main__":  # before torch loads: the thread policy, and a bad group choice answered in seconds
    from rl_uav.experiment.preflight import preflight

    preflight("evaluate")

import json

from omegaconf import DictConfig, OmegaConf

from rl_uav.errors import check_seed
from rl_uav.experiment.cli import hydra_app, typed
from rl_uav.experiment.configs import register
from rl_uav.experiment.evaluation import check_positions, evaluate_deployment
from rl_uav.physics import make_scenario
from rl_uav.physics.metrics import to_jsonable

register()


@hydra_app("evaluate")
def main(cfg: DictConfig) -> None:
    scenario = make_scenario(typed(cfg.scenario, "scenario"))
    channel = typed(cfg.channel, "channel")
    ev = typed(cfg.eval, "eval")
    positions = cfg.positions  # anything the command line gave: a list, a number, a word
    xy = check_positions(OmegaConf.to_container(positions) if OmegaConf.is_config(positions) else positions, scenario)
    metrics = evaluate_deployment(xy, scenario, channel, ev.fading_draws, check_seed(cfg.seed))
    print(json.dumps(to_jsonable(metrics)))


if __name__ == "__main__":
    main()
