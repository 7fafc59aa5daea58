"""results.json and what goes to the logger at the end of a run."""

from __future__ import annotations

import json
from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from rl_uav.atomic import atomic_write


def write_json_atomic(path: Path, obj) -> None:
    atomic_write(path, lambda tmp: Path(tmp).write_text(json.dumps(obj, indent=2)))


def flat_config(cfg: DictConfig) -> dict:
    """Dotted keys, TensorBoard-HParams-able values (None -> "None")."""
    out = {}

    def walk(prefix, node):
        for k, v in node.items():
            key = f"{prefix}{k}"
            if isinstance(v, dict):
                walk(key + ".", v)
            elif isinstance(v, (bool, int, float, str)):
                out[key] = v
            else:
                out[key] = str(v)

    walk("", OmegaConf.to_container(cfg, resolve=True))
    return out


def log_final(logger, cfg: DictConfig, results: dict) -> None:
    metrics = {}
    for part in ("time_avg", "final"):
        for k, v in results[part].items():
            if k != "per_user_mbps":
                metrics[f"hparam/{part}/{k}"] = v
                logger.log_scalar(f"eval/{part}/{k}", v, step=results["episodes"])
    metrics["hparam/train_seconds"] = results["train_seconds"]
    # run_name "." keeps the hparams next to the scalars, so HParams lists one row per run
    logger.experiment.add_hparams(flat_config(cfg), metrics, run_name=".")
