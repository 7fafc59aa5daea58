"""Checkpoints: everything a resumed run needs to continue the same random streams.

A checkpoint holds only tensors and plain numbers (it loads with
``torch.load(..., weights_only=True)``) and is written atomically, so a crash or a
kill while writing leaves the previous one intact.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict
from pathlib import Path

import torch
from omegaconf import DictConfig, OmegaConf

from rl_uav.atomic import atomic_write
from rl_uav.errors import ConfigError
from rl_uav.learners.generalist import GeneralistConfig
from rl_uav.physics.city import CityConfig

CHECKPOINT = "checkpoints/last.pt"


def save_checkpoint(path: Path, state: dict) -> None:
    atomic_write(path, lambda tmp: torch.save(state, tmp))


def load_checkpoint(resume: str) -> dict:
    path = Path(resume)
    if path.is_dir():
        path = path / CHECKPOINT
    if not path.is_file():
        raise ConfigError("train.resume", "must be a checkpoint file or a run dir holding checkpoints/last.pt", resume)
    try:
        # memory-mapped: a replay buffer at N = 20 is 6.7 GB, and a plain load holds it twice or
        # more while the learner copies it in (a rescore of one such run was killed at 21 GB)
        return torch.load(path, weights_only=True, mmap=True)
    except Exception as e:  # a truncated or foreign file: say so in one line
        raise ConfigError("train.resume", f"is not a readable rl_uav checkpoint ({type(e).__name__})", str(path)) from None


def fingerprint(cfg: DictConfig) -> str:
    """Everything that must match for a resume to continue the same run.

    The users CSV enters by its content, not its name: an edited file is another run.
    The evaluation settings do not enter: a finished run's checkpoint can be scored again
    under others (``train.resume=<its checkpoint> eval.policy=behaviour``) without training.
    """
    keep = {k: v for k, v in OmegaConf.to_container(cfg, resolve=True).items() if k not in ("train", "logger", "eval")}
    keep["num_envs"] = cfg.train.num_envs
    csv = OmegaConf.select(cfg, "scenario.users_csv")
    if csv and Path(csv).is_file():
        keep["users_csv_sha256"] = hashlib.sha256(Path(csv).read_bytes()).hexdigest()
    return json.dumps(keep, sort_keys=True, default=str)


#: config fields added after checkpoints were written, with the value that reproduces the runs
#: written without them: a checkpoint that lacks one is of a configuration that has this value
#: (gnn_ac's: its options' defaults, listed by its config)
ADDED_FIELDS = {("algo", "n_step"): 1, ("algo", "mixer"): "vdn", ("algo", "mixing_embed_dim"): 32, ("algo", "gain_features"): True,
                ("algo", "channel_model"): "textbook",
                ("channel", "los_model"): "sigmoid", ("channel", "city"): asdict(CityConfig()),
                **{("algo", name): getattr(GeneralistConfig, name) for name in GeneralistConfig.added_fields}}
#: config fields removed, with the value whose runs today's code repeats: a checkpoint that holds
#: one at that value is of this configuration
REMOVED_FIELDS = {("algo", name): value for name, value in GeneralistConfig.removed_fields.items()}


def same_run(saved: str | None, current: str) -> bool:
    """Whether a checkpoint's fingerprint is this configuration's. Checkpoints written before
    the evaluation settings left the fingerprint still hold them: they are ignored. A field of
    ``ADDED_FIELDS`` that the checkpoint lacks matches only its old value."""
    try:
        saved_keys = json.loads(saved) if saved else None
    except ValueError:
        return False
    if not isinstance(saved_keys, dict):
        return False
    saved_keys.pop("eval", None)
    current_keys = json.loads(current)
    for (group, name), old_value in ADDED_FIELDS.items():
        if isinstance(saved_keys.get(group), dict) and isinstance(current_keys.get(group), dict) and name not in saved_keys[group]:
            if name in current_keys[group] and current_keys[group][name] == old_value:
                saved_keys[group][name] = old_value
    for (group, name), kept_value in REMOVED_FIELDS.items():
        if isinstance(saved_keys.get(group), dict) and isinstance(current_keys.get(group), dict) and name not in current_keys[group]:
            if name in saved_keys[group] and saved_keys[group][name] == kept_value:
                del saved_keys[group][name]
    return saved_keys == current_keys


def global_rng_state() -> dict[str, torch.Tensor]:
    """The process-wide RNGs a run may draw from (torch's global generator)."""
    return {"torch": torch.get_rng_state()}


def restore_global_rng(state: dict[str, torch.Tensor]) -> None:
    torch.set_rng_state(state["torch"])


#: final states of runs trained in this process by a batch of runs (``rl_uav.experiment.batched``),
#: by run dir: the job that then runs in that dir takes its state from here, as from its checkpoint
HANDED_OVER: dict[str, dict] = {}


def hand_over(out: Path, state: dict) -> None:
    HANDED_OVER[str(Path(out).resolve())] = state


def take_handed_over(out: Path | None) -> dict | None:
    return None if out is None else HANDED_OVER.pop(str(Path(out).resolve()), None)
