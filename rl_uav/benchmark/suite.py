"""A benchmark suite (``conf/suite/<version>.yaml``): its tasks, their hashes and their jobs.

A task fixes everything a score depends on but the scheme: the overrides of
``conf/train.yaml`` (scenario, channel, slots), the graphs a scheme may use, the
reference graph of the normalisers, the seeds, the training budget in env steps and the
yardsticks' settings. Its *hash* covers all of that but the seeds, on the resolved
configuration (so ``scenario=paper`` and the same values typed out hash alike), and a
trace's users by the file's content, not its path.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from rl_uav.errors import ConfigError
from rl_uav.reporting.schemes import CITY_MAP  # a yardstick given the true city (algo.channel_model=city)

ROOT = Path(__file__).resolve().parents[2]
#: the conf/ folder the suites live in (installed: the package's rl_uav/conf)
CONF = Path(__file__).resolve().parents[1] / "conf" if (Path(__file__).resolve().parents[1] / "conf").is_dir() else ROOT / "conf"
#: the score's zero and unit, run on every task's reference graph for every reported seed pair
NORMALISERS = ("random_moves", "static_best")
#: yardsticks (planners): scored on the task's reference graph, with the task's settings
YARDSTICKS = ("random_moves", "static_best", "static_best_hold", "oracle", "tracker", "tracker_hold", "tracker_velocity")
#: what a task holds (besides the two keys every reader of the suite file relies on)
TASK_KEYS = {"overrides", "reference_graph", "graphs", "scenario_seeds", "learning_seeds", "tuning_scenario_seeds",
             "budget_env_steps", "yardsticks", "smoke", "unit", "map_yardsticks"}
#: the yardsticks a city task may also run with the city known (random moves plan nothing)
MAP_YARDSTICKS = tuple(y for y in YARDSTICKS if y != "random_moves")


@dataclass(frozen=True)
class Task:
    name: str
    overrides: tuple[str, ...]
    reference_graph: str
    graphs: tuple[str, ...]
    scenario_seeds: tuple[int, ...]
    learning_seeds: tuple[int, ...]
    tuning_scenario_seeds: tuple[int, ...]
    budget_env_steps: int
    yardsticks: dict = field(hash=False)
    smoke: bool = False
    #: the score's 1: ``static_best``, or in a city ``static_best+city_map`` (what the best held
    #: deployment really gets there; the textbook-model planners are then reference lines)
    unit: str = "static_best"
    #: yardsticks also run given the true city (rows ``<name>+city_map``): a city task's upper references
    map_yardsticks: tuple[str, ...] = ()

    @property
    def runs_expected(self) -> int:
        return len(self.scenario_seeds) * len(self.learning_seeds)

    def train_overrides(self) -> list[str]:
        """The task's overrides, a relative CSV path made absolute (it is resolved against
        the working directory, else the repository)."""
        out = []
        for o in self.overrides:
            key, _, value = o.partition("=")
            if key.endswith("users_csv") and value and not Path(value).is_absolute():
                path = Path(value) if Path(value).is_file() else ROOT / value
                o = f"{key}={path.resolve()}"
            out.append(o)
        return out


@dataclass(frozen=True)
class Suite:
    version: str
    tasks: tuple[Task, ...]

    def task(self, name: str) -> Task:
        for t in self.tasks:
            if t.name == name:
                return t
        raise ConfigError("task", f"must be one of {', '.join(t.name for t in self.tasks)}", name)


def _ints(name: str, value, at_least: int = 0) -> tuple[int, ...]:
    if not isinstance(value, list) or not all(isinstance(v, int) and not isinstance(v, bool) and v >= 0 for v in value):
        raise ConfigError(name, "must be a list of whole numbers >= 0", value)
    if len(value) < at_least:
        raise ConfigError(name, f"must hold at least {at_least} seed(s)", value)
    return tuple(value)


def parse_suite(raw: dict, smoke: bool = False) -> Suite:
    """The suite from its YAML (as a plain dict); ``smoke``: one seed pair, the smoke budget and settings."""
    version = raw.get("version")
    if not isinstance(version, str) or not version:
        raise ConfigError("suite.version", "must be a name, e.g. v1", version)
    tasks_raw = raw.get("tasks")
    if not isinstance(tasks_raw, dict) or not tasks_raw:
        raise ConfigError("suite.tasks", "must map task names to their settings", tasks_raw)
    tasks = []
    for name, t in tasks_raw.items():
        p = f"suite.tasks.{name}"
        unknown = set(t) - TASK_KEYS
        if unknown:
            raise ConfigError(f"{p}.{sorted(unknown)[0]}", f"is not a task setting; allowed: {', '.join(sorted(TASK_KEYS))}")
        if not isinstance(t.get("overrides"), list) or not all(isinstance(o, str) for o in t["overrides"]):
            raise ConfigError(f"{p}.overrides", "must be a list of Hydra override strings", t.get("overrides"))
        budget = t.get("budget_env_steps")
        if not isinstance(budget, int) or isinstance(budget, bool) or budget < 1:
            raise ConfigError(f"{p}.budget_env_steps", "must be a whole number of env steps >= 1", budget)
        graphs = tuple(t.get("graphs") or ())
        if t.get("reference_graph") not in graphs:
            raise ConfigError(f"{p}.reference_graph", f"must be one of the task's graphs ({', '.join(graphs)})", t.get("reference_graph"))
        yardsticks = dict(t.get("yardsticks") or {})
        overrides = list(t["overrides"])
        scenario_seeds = _ints(f"{p}.scenario_seeds", t.get("scenario_seeds"), 1)
        learning_seeds = _ints(f"{p}.learning_seeds", t.get("learning_seeds"), 1)
        if smoke:
            s = t.get("smoke") or {}
            budget = int(s.get("budget_env_steps", budget))
            overrides += list(s.get("overrides") or [])
            yardsticks = {k: {**yardsticks.get(k, {}), **v} for k, v in {**yardsticks, **(s.get("yardsticks") or {})}.items()}
            scenario_seeds, learning_seeds = scenario_seeds[:1], learning_seeds[:1]
        map_yardsticks = t.get("map_yardsticks") or []
        if not isinstance(map_yardsticks, list) or any(y not in MAP_YARDSTICKS for y in map_yardsticks):
            raise ConfigError(f"{p}.map_yardsticks", f"must be a list of yardsticks among {', '.join(MAP_YARDSTICKS)}", map_yardsticks)
        unit = t.get("unit", "static_best")
        units = ["static_best"] + ([f"static_best{CITY_MAP}"] if "static_best" in map_yardsticks else [])
        if unit not in units:
            raise ConfigError(f"{p}.unit", f"must be one of {', '.join(units)} (static_best+city_map needs static_best in map_yardsticks)", unit)
        tasks.append(Task(name, tuple(overrides), t["reference_graph"], graphs, scenario_seeds, learning_seeds,
                          _ints(f"{p}.tuning_scenario_seeds", t.get("tuning_scenario_seeds", [])),
                          budget, yardsticks, smoke, unit, tuple(map_yardsticks)))
    return Suite(version, tuple(tasks))


def load_suite(name: str, smoke: bool = False) -> Suite:
    path = CONF / "suite" / f"{name}.yaml"
    if not path.is_file():
        have = sorted(p.stem for p in (CONF / "suite").glob("*.yaml"))
        raise ConfigError("suite", f"must be one of {', '.join(have)}", name)
    return parse_suite(OmegaConf.to_container(OmegaConf.load(path), resolve=True), smoke)


def compose_train(overrides: list[str]) -> DictConfig:
    """``conf/train.yaml`` composed with ``overrides``, as ``python -m rl_uav.train`` would."""
    return _compose(tuple(overrides))


@lru_cache(maxsize=512)
def _compose(overrides: tuple[str, ...]) -> DictConfig:
    from hydra import compose, initialize_config_module
    from hydra.core.global_hydra import GlobalHydra
    from hydra.errors import HydraException

    from rl_uav.experiment.configs import register

    register()
    try:
        if GlobalHydra.instance().is_initialized():
            return compose("train", overrides=list(overrides))
        with initialize_config_module("rl_uav.conf", version_base="1.3"):
            return compose("train", overrides=list(overrides))
    except HydraException as e:
        raise ConfigError("overrides", f"do not compose ({str(e).strip().splitlines()[0]})", " ".join(overrides)) from None


def file_sha256(path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def env_key(cfg: DictConfig) -> dict:
    """What a task fixes of a run's resolved config, seeds excluded: scenario, channel,
    evaluation protocol and the training budget in env steps."""
    c = OmegaConf.to_container(cfg, resolve=True)
    # an option added later at the value that repeats the runs made without it changes no
    # task: leaving it out keeps the task's hash, so the old records still pool with new ones
    from rl_uav.experiment.checkpoints import ADDED_FIELDS

    for (group, name), value in ADDED_FIELDS.items():
        if group in ("scenario", "channel", "eval") and name in c[group] and c[group][name] == value:
            del c[group][name]
    scenario = {k: v for k, v in c["scenario"].items() if k != "seed"}
    if scenario.get("users_csv"):
        scenario["users_csv"] = file_sha256(scenario["users_csv"]) if Path(scenario["users_csv"]).is_file() else scenario["users_csv"]
    return {"scenario": scenario, "channel": c["channel"], "eval": c["eval"],
            "env_steps": int(c["train"]["episodes"]) * int(c["scenario"]["horizon"])}


def graph_key(cfg: DictConfig) -> dict:
    return OmegaConf.to_container(cfg.graph, resolve=True)


def episodes_for(task: Task) -> int:
    """The budget in episodes: env steps / slots per episode (rounded up)."""
    horizon = int(compose_train(task.train_overrides()).scenario.horizon)
    return -(-task.budget_env_steps // horizon)


def task_config(task: Task) -> DictConfig:
    """The task's resolved ``conf/train.yaml`` (default graph, no scheme) with its budget in episodes."""
    cfg = compose_train(task.train_overrides()).copy()
    cfg.train.episodes = episodes_for(task)
    return cfg


def graph_file(name: str) -> str:
    path = CONF / "graph" / f"{name}.yaml"
    return file_sha256(path) if path.is_file() else "missing"


@lru_cache(maxsize=64)
def task_hash(task: Task) -> str:
    """12 hex digits of the sha256 of the task's settings, seeds excluded (the allowed graphs
    by their config files' content: one composition per task)."""
    body = {"env": env_key(task_config(task)), "graphs": {g: graph_file(g) for g in task.graphs},
            "reference_graph": task.reference_graph, "yardsticks": task.yardsticks, "smoke": task.smoke}
    # set only where it is not the default, so the tasks made before it existed keep their hashes
    # (map_yardsticks adds reference rows and changes no score: left out, a task may gain one)
    if task.unit != "static_best":
        body["unit"] = task.unit
    return hashlib.sha256(json.dumps(body, sort_keys=True, default=str).encode()).hexdigest()[:12]


def task_row(task: Task, hash_: str | None = None) -> dict:
    """What a scorecard needs of a task: name, hash, reference graph, unit and the runs it asks for."""
    return {"name": task.name, "hash": hash_ or task_hash(task), "reference_graph": task.reference_graph, "unit": task.unit,
            "runs_expected": task.runs_expected}


def allowed_graph(task: Task, cfg: DictConfig) -> str | None:
    """The task's graph name that ``cfg``'s graph is (composed with the task's overrides:
    only the graphs whose ``name`` matches are composed), or None when it is none of them."""
    mine = graph_key(cfg)
    for g in task.graphs:
        if _graph_name(g) == mine.get("name") and graph_key(compose_train(task.train_overrides() + [f"graph={g}"])) == mine:
            return g
    return None


@lru_cache(maxsize=64)
def _graph_name(g: str):
    path = CONF / "graph" / f"{g}.yaml"
    return OmegaConf.load(path).get("name") if path.is_file() else None
