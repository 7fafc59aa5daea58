"""results.json and what goes to the logger at the end of a run."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from rl_uav.atomic import atomic_write
from rl_uav.errors import non_finite


def write_json_atomic(path: Path, obj) -> None:
    # allow_nan=False: a NaN or infinity is refused here, never written as a bare NaN token
    atomic_write(path, lambda tmp: Path(tmp).write_text(json.dumps(obj, indent=2, allow_nan=False)))


def config_sha256(cfg: DictConfig) -> str:
    """The whole resolved configuration but its bookkeeping (resume, progress bar): same hash, same job."""
    resolved = OmegaConf.to_container(cfg, resolve=True)
    resolved["train"] = {k: v for k, v in resolved["train"].items() if k not in ("resume", "progress")}
    return hashlib.sha256(json.dumps(resolved, sort_keys=True, default=str).encode()).hexdigest()


def non_finite_paths(obj) -> list[str]:
    """The dotted paths of every NaN or infinite number in a JSON-like object (lists by index)."""
    return [path for path, _ in non_finite(obj)]


class NonFiniteResults(RuntimeError):
    """A run ended with a NaN or infinite metric (a diverged learner, a broken channel)."""


def check_finite_results(results: dict) -> None:
    bad = non_finite_paths(results)
    if bad:
        more = f" and {len(bad) - 3} more" if len(bad) > 3 else ""
        raise NonFiniteResults(f"results: non-finite value at {', '.join(bad[:3])}{more}; results.json not written")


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
