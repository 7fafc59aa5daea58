"""The documentation's generated parts: every table of numbers, and the configuration reference.

    python -m rl_uav.reporting.docs tables             # fill every generated region of README.md and docs/
    python -m rl_uav.reporting.docs tables --check     # exit 1 and name the regions that are out of date
    python -m rl_uav.reporting.docs config-reference   # the configuration reference, to stdout
    python -m rl_uav.reporting.docs list               # every generator's name and its source

A generated region is Markdown between two comments::

    <!-- generated:NAME -->
    ... (written by the generator NAME; edits here are overwritten)
    <!-- /generated -->

Each generator reads only committed records (``experiments/results/*/results.csv`` or
``results.md``, which ``python -m rl_uav.report`` writes from the runs, and the benches' JSON
lines) or the code itself (the config schemas), never a live run, so the pages can be checked
anywhere: ``tests/test_docs.py`` regenerates every region and fails on any difference. A page
quotes no number of its own: it names the table.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import functools
import inspect
import json
import math
import re
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path


ROOT = Path(__file__).resolve().parents[2]
RESULTS = "experiments/results"
REGION = re.compile(r"(<!-- generated:(?P<name>[A-Za-z0-9_.\-]+) -->\n)(?P<body>.*?)(<!-- /generated -->)", re.S)
FENCE = re.compile(r"(^```.*?^```[^\n]*$)", re.S | re.M)
COMMAND = "python -m rl_uav.reporting.docs tables"


class DocsError(ValueError):
    """A region or a record the generators cannot use: one line, exit 2."""


def fmt(x: float) -> str:
    """The report's number format (``rl_uav.reporting.tables``): 3 significant digits below 1, else 2 decimals."""
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "—"
    return f"{x:.3g}" if abs(x) < 1 else f"{x:.2f}"


def read_results(root: Path, folder: str) -> list[dict]:
    """The rows of a committed results.csv, numbers as floats (NaN where the report left a cell empty)."""
    path = root / RESULTS / folder / "results.csv"
    if not path.is_file():
        raise DocsError(f"{path.relative_to(root)}: no such committed report")
    rows = []
    with path.open(newline="") as f:
        for r in csv.DictReader(f):
            for k in ("runs", "tasks", "iqm", "ci_low", "ci_high", "mean", "std", "paper"):
                r[k] = float(r[k]) if r[k] not in ("", None) else math.nan
            rows.append(r)
    return rows


@dataclass(frozen=True)
class ResultsTable:
    """One table of a committed report's results.csv: a row per (scheme, setting), a column per metric.

    ``settings``: the settings shown ('' is the default), in this order, or every one; ``schemes``:
    the scheme ids shown, in the report's order, or every one; ``ratio_to``: a scheme id whose IQM
    of the first metric divides every row's (a column "of <name>"), under the row's own setting.
    """

    folder: str
    metrics: tuple[tuple[str, str], ...]
    settings: tuple[str, ...] | None = ("",)
    schemes: tuple[str, ...] | None = None
    ratio_to: str | None = None
    interval: bool = True
    paper: bool = False
    note: str = ""

    def source(self) -> str:
        return f"{RESULTS}/{self.folder}/results.csv"

    def __call__(self, root: Path) -> str:
        rows = read_results(root, self.folder)
        cell = {(r["scheme"], r["setting"], r["metric"]): r for r in rows}
        groups = list(dict.fromkeys((r["scheme"], r["setting"]) for r in rows))  # the report's order
        if self.settings is not None:
            groups = sorted((g for g in groups if g[1] in self.settings), key=lambda g: self.settings.index(g[1]))
        if self.schemes is not None:
            groups = [g for g in groups if g[0] in self.schemes]
        if not groups:
            raise DocsError(f"{self.source()}: no rows for settings {self.settings} and schemes {self.schemes}")
        name = {r["scheme"]: r["name"] for r in rows}
        several = len({g[1] for g in groups}) > 1
        head = (["setting"] if several else []) + ["scheme", "runs"] + [h for _, h in self.metrics]
        if self.ratio_to:
            head.append(f"of {name.get(self.ratio_to, self.ratio_to).removeprefix('extra: ')}")
        if self.paper:
            head.append("paper (total / priority)")
        out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for scheme, setting in groups:
            cells = [cell.get((scheme, setting, m)) for m, _ in self.metrics]
            if all(c is None or math.isnan(c["iqm"]) for c in cells):
                continue  # e.g. a scheme that does not train has no training time
            first = next((c for c in cells if c), None)
            line = ([setting or "default"] if several else []) + [name[scheme], f"{first['runs']:.0f}" if first else ""]
            line += [self._value(c) for c in cells]
            if self.ratio_to:
                ref = cell.get((self.ratio_to, setting, self.metrics[0][0]))
                line.append(f"{cells[0]['iqm'] / ref['iqm']:.2f}" if ref and cells[0] else "")
            if self.paper:  # the paper's time-averaged figures, as it prints them
                figures = [cell.get((scheme, setting, m)) for m in PAPER_METRICS]
                line.append(" / ".join(f"{c['paper']:g}" for c in figures if c and not math.isnan(c["paper"])))
            out.append("| " + " | ".join(line) + " |")
        out.append("")
        out.append(f"IQM over runs{' with its 95 % two-level interval' if self.interval else ''}; from `{self.source()}`"
                   f" by `{COMMAND}`.{' ' + self.note if self.note else ''}")
        return "\n".join(out)

    def _value(self, c: dict | None) -> str:
        if not c:
            return ""
        if not self.interval or math.isnan(c["ci_low"]):
            return fmt(c["iqm"])
        return f"{fmt(c['iqm'])} [{fmt(c['ci_low'])}, {fmt(c['ci_high'])}]"


@dataclass(frozen=True)
class ReportSection:
    """The first table under a heading of a committed results.md (what ``rl_uav.report`` wrote from the runs)."""

    folder: str
    heading: str
    file: str = "results.md"
    keep: Callable[[str], bool] | None = None  # rows to keep (the header always stays)
    columns: tuple[str, ...] | None = None  # the columns to keep, by header (a quantity another table shows stays there)

    def source(self) -> str:
        return f"{RESULTS}/{self.folder}/{self.file}"

    def __call__(self, root: Path) -> str:
        path = root / self.source()
        if not path.is_file():
            raise DocsError(f"{self.source()}: no such committed report")
        lines = path.read_text().splitlines()
        try:
            start = next(i for i, line in enumerate(lines) if line.lstrip("# ").strip() == self.heading and line.startswith("#"))
        except StopIteration:
            raise DocsError(f"{self.source()}: no section '{self.heading}'") from None
        table = []
        for line in lines[start + 1:]:
            if line.startswith("|"):
                table.append(line)
            elif table or line.startswith("#"):
                break
        if not table:
            raise DocsError(f"{self.source()}: section '{self.heading}' has no table")
        rows = table[:2] + [r for r in table[2:] if self.keep is None or self.keep(r)]
        if self.columns is not None:
            cells = [[c.strip() for c in r.strip().strip("|").split("|")] for r in rows]
            missing = [c for c in self.columns if c not in cells[0]]
            if missing:
                raise DocsError(f"{self.source()}: section '{self.heading}' has no column {', '.join(missing)}")
            index = [cells[0].index(c) for c in self.columns]
            rows = ["| " + " | ".join(r[i] for i in index) + " |" for r in cells]
            rows[1] = "|" + "---|" * len(index)
        return "\n".join(rows + ["", f"From `{self.source()}` (section *{self.heading}*) by `{COMMAND}`."])


@dataclass(frozen=True)
class JsonLinesTable:
    """A bench's committed JSON lines as a table: one row per line, the given keys as columns."""

    path: str
    columns: tuple[tuple[str, str], ...]
    measured: str  # where and how: the machine, the command and the load it ran under
    more: tuple[str, ...] = ()  # further files of the same bench, their rows after the first's

    def source(self) -> str:
        return self.path

    def __call__(self, root: Path) -> str:
        records = []
        for path in (self.path, *self.more):
            file = root / path
            if not file.is_file():
                raise DocsError(f"{path}: no such committed record")
            records += [json.loads(line) for line in file.read_text().splitlines() if line.strip()]
        out = ["| " + " | ".join(h for _, h in self.columns) + " |", "|" + "---|" * len(self.columns)]
        for r in records:
            out.append("| " + " | ".join(self._cell(r, k) for k, _ in self.columns) + " |")
        files = ", ".join(f"`{p}`" for p in (self.path, *self.more))
        return "\n".join(out + ["", f"{self.measured} From {files} by `{COMMAND}`."])

    @staticmethod
    def _cell(r: dict, key: str) -> str:
        if "refused" in r and key not in ("scheme", "N"):
            return "refused" if key == "stage1_s" else ""
        v = r.get(key)
        if v is None:
            return "-"
        if isinstance(v, float):
            return f"{v:.4g}"
        return str(v).replace("|", "\\|")  # a pipe inside a cell (an error message's "a|b") is text


def placeholder(text: str) -> Callable[[Path], str]:
    """A region another part of the project fills (its generator replaces this one at merge)."""
    def gen(root: Path) -> str:
        return text
    gen.source = lambda: "(none yet)"
    return gen


# ---- the configuration reference --------------------------------------------------------------

FIELD = re.compile(r"^(?P<indent>\s+)(?P<name>[a-z_][a-z0-9_]*)\s*:\s*(?P<type>[^=#]+?)\s*(=\s*(?P<default>[^#]*?))?\s*(#\s*(?P<comment>.*))?$")


def field_comments(cls: type) -> dict[str, str]:
    """name -> the comment that documents a dataclass field: the comment lines just above it and the
    one at the end of its line, as the schemas are written."""
    try:
        source = inspect.getsource(cls)
    except (OSError, TypeError):
        return {}
    out, block = {}, []
    for line in source.splitlines()[1:]:
        stripped = line.strip()
        if stripped.startswith("def ") or stripped.startswith("@"):
            break  # the methods: no more fields
        if stripped.startswith("#"):
            block.append(stripped.lstrip("#").strip())
            continue
        m = FIELD.match(line)
        if m and m["name"] in {f.name for f in dataclasses.fields(cls)}:
            parts = [" ".join(block).strip(), (m["comment"] or "").strip()]
            out[m["name"]] = "; ".join(p for p in parts if p)
        block = [] if not stripped.startswith("#") else block
    return out


def default_text(f: dataclasses.Field) -> str:
    if f.default is not dataclasses.MISSING:
        value = f.default
    elif f.default_factory is not dataclasses.MISSING:
        value = f.default_factory()
    else:
        return "(required)"
    if dataclasses.is_dataclass(value):
        return "(a nested config)"
    return "`null`" if value is None else f"`{json.dumps(value) if isinstance(value, (list, dict, str)) else value}`"


def type_text(f: dataclasses.Field) -> str:
    t = f.type if isinstance(f.type, str) else getattr(f.type, "__name__", str(f.type))
    return f"`{t}`".replace("|", "\\|")


def options(root: Path, group: str) -> list[str]:
    folder = root / "conf" / group
    return sorted(p.stem for p in folder.glob("*.yaml")) if folder.is_dir() else []


def schema_table(cls: type, composed: dict | None = None) -> list[str]:
    """A schema's fields; ``composed``: the values a run gets from the YAML that extends it, shown
    where they differ from the schema's default (the YAML sets them)."""
    comments = field_comments(cls)
    out = ["| field | type | default | in a run | meaning |", "|---|---|---|---|---|"]
    for f in dataclasses.fields(cls):
        text = comments.get(f.name, "").replace("|", "\\|")
        default = default_text(f)
        run = ""
        if composed is not None and f.name in composed:
            value = composed[f.name]
            shown = "`null`" if value is None else f"`{json.dumps(value) if isinstance(value, (list, dict, str)) else value}`"
            run = shown if shown != default else ""
        out.append(f"| `{f.name}` | {type_text(f)} | {default} | {run} | {text} |")
    return out


@functools.lru_cache(maxsize=1)  # one composition per process: the regeneration and the reference share it
def composed_configs() -> tuple[dict, dict]:
    """(group -> its values in ``python -m rl_uav.train``'s default composition, algo -> its values
    under ``+algo=NAME``), as plain containers."""
    from hydra import compose, initialize_config_module
    from omegaconf import OmegaConf

    from rl_uav.experiment.configs import SCHEMAS, register
    from rl_uav.learners import LEARNERS
    from rl_uav.planners import PLANNERS

    register()
    with initialize_config_module("rl_uav.conf", version_base="1.3"):
        base = compose("train")
        groups = {g: OmegaConf.to_container(base[g], resolve=False) for g in SCHEMAS if g in base}
        algos = {name: OmegaConf.to_container(compose("train", [f"+algo={name}"]).algo, resolve=False)
                 for name in {**LEARNERS, **PLANNERS}}
    return groups, algos


def config_reference(root: Path = ROOT) -> str:
    """Every config group's schema (the dataclasses stored in Hydra's ConfigStore by
    ``rl_uav.experiment.configs.register``): its options in ``conf/``, and per field its type,
    default and the comment that documents it in the code."""
    from rl_uav.experiment.configs import SCHEMAS
    from rl_uav.learners import LEARNERS
    from rl_uav.planners import PLANNERS

    groups, algos = composed_configs()
    out = ["*default* is the schema's; *in a run* is the value `python -m rl_uav.train` composes "
           "(`conf/train.yaml`'s default options, or `+algo=NAME`'s YAML) where it differs.", ""]
    for group, cls in SCHEMAS.items():
        out += [f"### `{group}`", "", _doc(cls), ""]
        names = options(root, group)
        if names:
            out += ["Options (`conf/" + group + "/`): " + ", ".join(f"`{n}`" for n in names) + ".", ""]
        out += schema_table(cls, groups.get(group)) + [""]
    out += ["### `algo`", "",
            "Chosen with `+algo=NAME` (or through `+experiment=`); each algorithm has a schema of its own, "
            "stored as `algo/NAME_schema`.", ""]
    for name, algo in {**LEARNERS, **PLANNERS}.items():
        kind = "learner" if name in LEARNERS else "planner (a yardstick: it reads the model)"
        out += [f"#### `algo={name}`", "", f"A {kind}: `{algo.__module__}.{algo.__name__}`. {_doc(algo.config_class)}", ""]
        out += schema_table(algo.config_class, algos.get(name)) + [""]
    experiments = options(root, "experiment")
    presets = options(root, "preset")
    out += ["### `experiment` and `preset`", "",
            "Named schemes (`+experiment=NAME`, `conf/experiment/`): " + ", ".join(f"`{n}`" for n in experiments) + ".", "",
            "Presets (`+preset=NAME`, `conf/preset/`): " + ", ".join(f"`{n}`" for n in presets) + ".", ""]
    return "\n".join(out).rstrip() + "\n\nGenerated from the schemas by `python -m rl_uav.reporting.docs config-reference`."


def _doc(cls: type) -> str:
    doc = inspect.getdoc(cls) or ""
    if doc.startswith(f"{cls.__name__}("):  # the dataclass's generated signature, not a docstring
        return ""
    return " ".join(doc.split("\n\n")[0].split())


def put_between_markers(page: Path, marker: str, text: str) -> None:
    """Replace what lies in the generated region ``marker`` of ``page`` (a study script's ``--docs``)."""
    begin, end = f"<!-- generated:{marker} -->", "<!-- /generated -->"
    body = page.read_text()
    if begin not in body or end not in body:
        raise SystemExit(f"--docs: {page} has no {begin} ... {end} markers")
    head, rest = body.split(begin, 1)
    page.write_text(head + begin + "\n" + text + rest[rest.index(end):])


def _leaderboard_runs(root: Path, version: str) -> list[dict]:
    """A committed leaderboard's runs; a missing or empty one is an error, never an empty table."""
    from rl_uav.benchmark import records

    path = root / "experiments" / "leaderboard" / version / "runs.jsonl.gz"
    runs = records.read_jsonl_gz(path)
    if not runs:
        raise DocsError(f"{path.relative_to(root)}: no such committed record (or no runs in it)")
    return runs


def _leaderboard(root: Path, version: str) -> str:
    """The benchmark's aggregate table, from the committed leaderboard's runs.jsonl.gz."""
    from rl_uav.benchmark import scorecard
    from rl_uav.benchmark.leaderboard import tasks_of

    runs = _leaderboard_runs(root, version)
    card = scorecard.build(runs, tasks_of(version, runs), version)  # the table needs no PoIs (870 bootstraps)
    return scorecard.leaderboard_table(card).rstrip("\n") + (
        f"\n\nFrom `experiments/leaderboard/{version}/runs.jsonl.gz` by `python -m rl_uav.reporting.docs tables`; "
        f"the full leaderboard with every task's scorecard: `experiments/leaderboard/{version}/leaderboard.md`.")


def _city_tasks(root: Path, version: str) -> str:
    """The benchmark's city tasks: the model-mismatch table and the learners against the causal trackers."""
    from rl_uav.benchmark.cities import city_task_tables
    from rl_uav.benchmark.leaderboard import tasks_of

    runs = _leaderboard_runs(root, version)
    return city_task_tables(runs, tasks_of(version, runs)).rstrip("\n") + (
        f"\n\nFrom `experiments/leaderboard/{version}/runs.jsonl.gz` by `python -m rl_uav.reporting.docs tables`.")


def _feature_worth(root: Path, version: str) -> str:
    """The deep learner with and without its gain-table features, with and without a city."""
    from rl_uav.benchmark.cities import feature_worth_table
    from rl_uav.benchmark.leaderboard import tasks_of

    runs = _leaderboard_runs(root, version)
    return feature_worth_table(runs, tasks_of(version, runs)).rstrip("\n") + (
        f"\n\nFrom `experiments/leaderboard/{version}/runs.jsonl.gz` by `python -m rl_uav.reporting.docs tables`.")


def _learner_picks(root: Path, version: str) -> str:
    """Which learner for which task: the learners by score per task, the best against the causal tracker."""
    from rl_uav.benchmark.leaderboard import tasks_of
    from rl_uav.benchmark.picks import picks_table

    runs = _leaderboard_runs(root, version)
    return picks_table(runs, tasks_of(version, runs)).rstrip("\n") + (
        f"\n\nFrom `experiments/leaderboard/{version}/runs.jsonl.gz` by `python -m rl_uav.reporting.docs tables`.")


def _city_table(root: Path, study: str) -> str:
    from rl_uav.reporting.cities import los_table, mismatch_table

    records = json.loads((root / "experiments" / "results" / study / "records.json").read_text())
    return (los_table if study == "city_los" else mismatch_table)(records).rstrip("\n")


def _deep_health(root: Path, *folders: str) -> str:
    """Collapsed deep runs, per report, from each report's committed records."""
    from rl_uav.reporting.health import archive_runs, health_rows, health_table

    rows = {}
    for folder in folders:
        archive = root / RESULTS / folder / "runs.jsonl.gz"
        if not archive.is_file():
            raise DocsError(f"{RESULTS}/{folder}/runs.jsonl.gz: no such committed archive")
        rows[f"`{folder}`"] = health_rows(archive_runs(archive))
    return health_table(rows).rstrip("\n") + ("\n\nFrom each report's committed records (`runs.jsonl.gz`, every run's training curve) "
                                             "by `python -m rl_uav.reporting.docs tables`; `python experiments/studies/deep_health.py` "
                                             "prints the same for any run folders.")


# ---- the registry ------------------------------------------------------------------------------

PAPER_METRICS = ("time_avg.total_mbps", "time_avg.priority_mbps")  # the paper prints total and priority throughput
TOTAL = (("time_avg.total_mbps", "total, time-avg [Mbps]"),)
HEADLINE = (("time_avg.total_mbps", "total, time-avg [Mbps]"), ("time_avg.priority_mbps", "priority, time-avg [Mbps]"),
            ("final.total_mbps", "total, final [Mbps]"), ("time_avg.outage_fraction", "outage"), ("time_avg.jain", "Jain"))
THROUGHPUT = (("time_avg.total_mbps", "total, time-avg [Mbps]"), ("time_avg.priority_mbps", "priority, time-avg [Mbps]"),
              ("final.total_mbps", "total, final [Mbps]"))
COST = (("train_seconds", "training [s]"), ("env_steps_per_second", "env-steps/s"))
ROBUST = ("channel.alpha_ol=0.8", "channel.alpha_ol=1.0", "channel.interference=co_channel", "graph.chains=1", "graph.prescreen=global")
PAPER_SCHEMES = ("ra_qagc", "gc_kmeans", "kmeans", "gc_snrp", "random")
CONTENTION = (("job", "job"), ("neighbours", "busy neighbours"), ("ideal", "ideal slowdown"), ("old_seconds", "torch defaults [s]"),
              ("old_slowdown", "slowdown"), ("new_seconds", "thread policy [s]"), ("new_range", "its range [s]"),
              ("new_slowdown", "slowdown"), ("new_over_ideal", "policy / ideal"), ("load_before", "load before"))
BAD_INPUT = (("what", "mistake"), ("command", "command"), ("cache", "schema cache"), ("seconds", "answered in [s]"),
             ("exit", "exit"), ("lines", "lines"), ("first_line", "the answer"))
SMOKE_BENCH = (("scheme", "scheme"), ("suite", "suite"), ("tasks", "tasks"), ("launch", "sweeps run in"), ("seconds", "wall [s]"),
               ("aggregate_iqm", "aggregate IQM (smoke)"), ("load_before", "load before"))
SMOKE_BENCH_FULL = (("scheme", "scheme"), ("suite", "suite"), ("budget", "budget"), ("tasks", "tasks"), ("launch", "sweeps run in"),
                    ("reused", "runs reused"), ("seconds", "wall [s]"), ("aggregate_iqm", "aggregate IQM"), ("load_before", "load before"))
BATCHED_RUNS = (("scheme", "scheme"), ("episodes", "episodes a run"), ("runs", "R runs"), ("scenario_seeds", "scenario seeds"),
                ("wall_s", "wall [s]"), ("wall_s_per_run", "wall per run [s]"), ("over_one_run", "wall / one run's"),
                ("speed_up", "speed-up over R separate jobs"), ("train_s_per_run", "training per run [s]"), ("load_before", "load before"),
                ("cpu", "CPU vector unit"))
FLEET = (("scheme", "scheme"), ("N", "N"), ("K", "K"), ("M", "M"), ("stage1_s", "stage 1 [s]"),
         ("train_s_per_episode", "train [s/episode]"), ("setup_s", "setup [s]"), ("eval_steps_per_s", "eval [env-steps/s]"),
         ("peak_rss_mb", "peak RSS [MB]"))


def _setting_rows(*settings: str) -> Callable[[str], bool]:
    return lambda row: row.split("|")[1].strip() in settings


GENERATORS: dict[str, Callable[[Path], str]] = {
    "leaderboard": lambda root: _leaderboard(root, "v2"),
    "config-reference": lambda root: config_reference(root),
    # the city studies (their records: experiments/results/city_los/, city_mismatch/)
    "city_los": lambda root: _city_table(root, "city_los"),
    "city_mismatch": lambda root: _city_table(root, "city_mismatch"),
    "city-tasks": lambda root: _city_tasks(root, "v2"),
    "feature-worth": lambda root: _feature_worth(root, "v2"),
    "learner-picks": lambda root: _learner_picks(root, "v2"),
    # the paper comparison (ten scenario seeds)
    # the main part at default settings, every job's record committed (runs.jsonl.gz)
    "paper10-headline": ResultsTable("paper10_headline", HEADLINE, paper=True,
                                     note="Scenario seeds 0-9 x learning seeds 0-2, default settings, every job's record "
                                          "committed (`runs.jsonl.gz`); *paper*: the figures the paper reports."),
    "paper10-claims": ReportSection("paper10", "The paper's conclusions under each setting"),
    "paper10_headline-claims": ReportSection("paper10_headline", "The paper's conclusions under each setting"),
    "paper10-yardsticks": ReportSection("paper10_headline", "Against the yardsticks", columns=("scheme", "runs", "of static_best", "of tracker")),
    "paper10-robustness": ResultsTable("paper10", THROUGHPUT, settings=ROBUST, schemes=PAPER_SCHEMES),
    "paper10-cost": ResultsTable("paper10", COST, interval=False,
                                 note="The training loop's wall time, measured in the comparison's own jobs "
                                      "(`experiments/reproduce/paper10.sh`): a run's share of its batch's time (the batched "
                                      "launcher, a batch per scheme and scenario seed), with another job queue on the other core "
                                      "of the project's 2-core CPU machine, torch 2.13.0: a measure of cost under that load, not "
                                      "of speed alone."),
    "deep17-yardsticks": ReportSection("deep17", "Against the yardsticks"),
    "deep17-claims": ReportSection("deep17", "The paper's conclusions under each setting"),
    "deep-health": lambda root: _deep_health(root, "deep17", "deep_co_channel", "deep_alpha", "mobility_deep"),
    "deep-co-channel": ReportSection("deep_co_channel", "Against the yardsticks"),
    "deep-alpha": ReportSection("deep_alpha", "Against the yardsticks"),
    "sweep-dqn": ResultsTable("sweep_dqn", (("time_avg.total_mbps", "total, time-avg [Mbps]"), ("final.total_mbps", "total, final [Mbps]")),
                              settings=None, interval=False, note="One run per cell (learning seed 0, scenario seed 0)."),
    "sweep-gnn": ResultsTable("sweep_gnn", (("time_avg.total_mbps", "total, time-avg [Mbps]"), ("final.total_mbps", "total, final [Mbps]")),
                              settings=None, interval=False, note="One run per cell (learning seed 0, scenario seed 0), 2000 episodes."),
    # moving users
    "mobility-yardsticks": ReportSection("mobility", "Against the yardsticks"),
    "mobility-deep": ReportSection("mobility_deep", "Against the yardsticks"),
    "static-yardsticks": ReportSection("static_yardsticks", "Against the yardsticks"),
    # scale
    "scale-fleet-cost": JsonLinesTable(f"{RESULTS}/scale19/bench_fleet.jsonl", FLEET,
                                       "Measured by `python experiments/bench/bench_fleet.py` (a fresh process per scheme and "
                                       "size, 20 timed training episodes after a warm-up batch) on the project's 2-core CPU "
                                       "machine with the comparison's two jobs on the same cores: read it for growth with N, "
                                       "not for absolute speed."),
    "scale-fleet-cost-after": JsonLinesTable(f"{RESULTS}/scale19/bench_fleet_deep_after.jsonl", FLEET,
                                             "`python experiments/bench/bench_fleet.py --schemes vdn,igcvis` after the "
                                             "observations stopped copying each waypoint's gain slice every step, with 3 to 4 "
                                             "other jobs on the 2 cores (more than the run above, so small sizes read slower)."),
    # the busy laptop (docs/performance.md)
    "busy-contention-iql": JsonLinesTable(f"{RESULTS}/busy_laptop/contention_iql.jsonl", CONTENTION,
                                          "`python experiments/bench/contention.py --episodes 300 --neighbours 0 1 2 4 --repeats 3` "
                                          "(`experiments/reproduce/busy_laptop.sh`): the median of 3 runs per cell and the range of the "
                                          "policy's 3, on the project's 2-core CPU machine with no other job during the bench (the "
                                          "last column is the 1-min load average as it started, which still counted a job stopped "
                                          "just before)."),
    "busy-contention-deep": JsonLinesTable(f"{RESULTS}/busy_laptop/contention_jutap.jsonl", CONTENTION,
                                           "One run of each deep scheme (40 episodes), the median of 2 per cell, alone and beside 2 "
                                           "busy loops, from the same script.",
                                           more=tuple(f"{RESULTS}/busy_laptop/contention_{s}.jsonl" for s in ("igcvis", "vdn", "mappo"))),
    "busy-bad-input": JsonLinesTable(f"{RESULTS}/busy_laptop/bad_input_warm.jsonl", BAD_INPUT,
                                     "`python experiments/bench/bad_input.py --repeats 3` (the median of 3, the schema cache warm: "
                                     "any earlier run wrote it), then `--cold` (an empty cache each time: the first command after "
                                     "an install or an edit), from the same script.",
                                     more=(f"{RESULTS}/busy_laptop/bad_input_cold.jsonl",)),
    "batched-runs": JsonLinesTable(f"{RESULTS}/batched_runs/batched.jsonl", BATCHED_RUNS,
                                   "`bash experiments/reproduce/batched_runs.sh` (`python experiments/bench/batched.py` per scheme; "
                                   "each R a whole `hydra/launcher=batched` multirun process: start-up, stage 1 from the cache, "
                                   "training, evaluation, writing; R = 1 is the separate job), with `OMP_NUM_THREADS=1` on the "
                                   "project's 2-core CPU machine with nothing else running (the load column: the 1-min load average "
                                   "as each command started, which also counts the bench's previous command). Each R = 1 row and "
                                   "the rows below it are one command, run side by side: compare those only."),
    "benchmark-full": JsonLinesTable(f"{RESULTS}/benchmark_full/full.jsonl", SMOKE_BENCH_FULL,
                                     "`bash experiments/reproduce/benchmark_full.sh` (`python experiments/bench/smoke.py --schemes ra_qagc --suite v1 "
                                     "--budget full --batched --workers 2 --reuse-leaderboard`: into a fresh store, the leaderboards' other runs "
                                     "reused, the stage-1 graphs cached), on the project's 2-core CPU machine with nothing else running "
                                     "(the load column). Its runs are the leaderboard's RA-QAGC runs to the digit: the aggregate is the "
                                     "leaderboard's."),
    "benchmark-smoke": JsonLinesTable(f"{RESULTS}/benchmark_smoke/smoke.jsonl", SMOKE_BENCH,
                                      "`bash experiments/reproduce/benchmark_smoke.sh` (`python experiments/bench/smoke.py --schemes mappo static_best`, then `--schemes ra_qagc "
                                      "--per-sweep`; each command into a fresh store, the stage-1 graphs cached), on the project's "
                                      "2-core CPU machine beside two or three busy processes (this session's training queue and tests; "
                                      "the load column): the rows of one command ran side by side, compare those only."),
}


def _scale_section(root: Path) -> str:
    """scale.md is one table: the whole file."""
    path = root / RESULTS / "scale19" / "scale.md"
    if not path.is_file():
        raise DocsError(f"{RESULTS}/scale19/scale.md: no such committed report")
    table = [line for line in path.read_text().splitlines() if line.startswith("|")]
    return "\n".join(table + ["", f"From `{RESULTS}/scale19/scale.md` (written by `experiments/reproduce/scale_table.py`) by `{COMMAND}`."])


GENERATORS["scale-comparison"] = _scale_section
_scale_section.source = lambda: f"{RESULTS}/scale19/scale.md"


def pages(root: Path) -> list[Path]:
    """README.md and every Markdown page under docs/."""
    docs = sorted((root / "docs").rglob("*.md")) if (root / "docs").is_dir() else []
    return [p for p in [root / "README.md", *docs] if p.is_file()]


def fill(text: str, root: Path, where: str = "") -> str:
    """The text with every generated region rewritten by its generator."""
    def body(m: re.Match) -> str:
        name = m["name"]
        if name not in GENERATORS:
            raise DocsError(f"{where}: generated region '{name}' has no generator; choose one of {', '.join(GENERATORS)}")
        return m.group(1) + GENERATORS[name](root).rstrip("\n") + "\n" + m.group(4)
    parts = FENCE.split(text)  # a region shown inside a fenced code block is an example, not a region
    return "".join(part if i % 2 else REGION.sub(body, part) for i, part in enumerate(parts))


def stale_regions(root: Path = ROOT) -> dict[Path, str]:
    """page -> its text with every region regenerated, for each page whose regions are out of date."""
    out = {}
    for page in pages(root):
        text = page.read_text()
        new = fill(text, root, str(page.relative_to(root)))
        if new != text:
            out[page] = new
    return out


def regions(root: Path = ROOT) -> dict[str, list[Path]]:
    """generator name -> the pages that hold a region of it."""
    out: dict[str, list[Path]] = {}
    for page in pages(root):
        for m in REGION.finditer("".join(FENCE.split(page.read_text())[::2])):
            out.setdefault(m["name"], []).append(page)
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m rl_uav.reporting.docs", description=__doc__.split("\n")[0])
    sub = p.add_subparsers(dest="command", required=True)
    t = sub.add_parser("tables", help="fill every generated region of README.md and docs/")
    t.add_argument("--check", action="store_true", help="write nothing; exit 1 if any region is out of date")
    sub.add_parser("config-reference", help="print the configuration reference")
    sub.add_parser("list", help="every generator, its source and the pages that use it")
    p.add_argument("--root", type=Path, default=ROOT, help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    try:
        if args.command == "config-reference":
            print(config_reference(args.root))
            return 0
        if args.command == "list":
            used = regions(args.root)
            for name, gen in GENERATORS.items():
                source = gen.source() if hasattr(gen, "source") else "the code"
                print(f"{name}: {source}; used in {', '.join(str(q.relative_to(args.root)) for q in used.get(name, [])) or 'no page'}")
            return 0
        stale = stale_regions(args.root)
        for page, text in stale.items():
            if args.check:
                print(f"out of date: {page.relative_to(args.root)} (run {COMMAND})")
            else:
                page.write_text(text)
                print(f"wrote {page.relative_to(args.root)}")
        return 1 if (args.check and stale) else 0
    except DocsError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
