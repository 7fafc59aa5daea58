"""Typed config schemas, registered with Hydra's ConfigStore.

Each group's YAML files in ``conf/`` start from the schema stored here
(``defaults: [schema, _self_]``), so a typo'd key or a wrong type fails at
composition and the values are validated by the dataclass's ``validate``.
"""

from __future__ import annotations

from dataclasses import dataclass

from hydra.core.config_store import ConfigStore

from rl_uav.errors import check_range
from rl_uav.condensation import GraphConfig
from rl_uav.physics import ChannelConfig, ScenarioConfig


@dataclass
class EvalConfig:
    """Greedy evaluation: fading draws averaged, fixed start of the rollouts."""

    fading_draws: int = 32
    start_seed: int = 2024  # the fixed start waypoints of evaluation rollouts

    def validate(self, prefix: str = "eval") -> "EvalConfig":
        check_range(f"{prefix}.fading_draws", self.fading_draws, 1, 100_000)
        check_range(f"{prefix}.start_seed", self.start_seed, 0, 2**63 - 1)
        return self


SCHEMAS: dict[str, type] = {
    "scenario": ScenarioConfig,
    "channel": ChannelConfig,
    "eval": EvalConfig,
    "graph": GraphConfig,
}


def register(extra: dict[str, type] | None = None) -> None:
    """Store every group schema under the name ``schema`` (idempotent)."""
    cs = ConfigStore.instance()
    for group, node in {**SCHEMAS, **(extra or {})}.items():
        cs.store(group=group, name="schema", node=node)
