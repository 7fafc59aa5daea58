"""The documentation: generated tables current, the reference complete, the README a front door."""

from __future__ import annotations

import dataclasses
import re
import shutil
import subprocess
import sys

import pytest

from rl_uav.reporting import docs
from tests.conftest import ROOT

RESULTS = ROOT / "experiments" / "results"


def test_every_generated_region_of_the_readme_and_the_docs_is_current():
    # the regeneration test: every table is rewritten from its committed record, and none may differ
    used = docs.regions(ROOT)
    assert {"paper10-headline", "config-reference", "leaderboard"} <= set(used)
    assert ROOT / "README.md" in used["paper10-headline"]
    stale = docs.stale_regions(ROOT)
    assert not stale, f"out of date (run python -m rl_uav.reporting.docs tables): {sorted(str(p.relative_to(ROOT)) for p in stale)}"


def test_every_generator_is_used_and_reads_a_record_that_is_committed():
    used = docs.regions(ROOT)
    assert set(docs.GENERATORS) == set(used), "a generator no page uses, or a region with no generator"
    for name, gen in docs.GENERATORS.items():
        source = getattr(gen, "source", lambda: "")()
        if source.startswith("experiments/"):
            assert (ROOT / source).is_file(), f"{name}: {source} is not committed"


def copy_tree(tmp_path, folders=("paper10_headline",)):
    """A project root in tmp_path: the given committed reports, and a page of one region each."""
    for folder in folders:
        shutil.copytree(RESULTS / folder, tmp_path / "experiments" / "results" / folder)
    (tmp_path / "docs").mkdir()
    page = tmp_path / "docs" / "page.md"
    page.write_text("# A page\n\n<!-- generated:paper10-headline -->\nstale text\n<!-- /generated -->\n\nafter\n")
    return page


def test_a_changed_record_changes_its_table_and_the_check_finds_the_stale_page(tmp_path, capsys):
    page = copy_tree(tmp_path)
    assert docs.main(["--root", str(tmp_path), "tables", "--check"]) == 1  # "stale text" is not the table
    assert "out of date: docs/page.md" in capsys.readouterr().out
    assert docs.main(["--root", str(tmp_path), "tables"]) == 0
    text = page.read_text()
    assert "stale text" not in text and text.endswith("<!-- /generated -->\n\nafter\n")
    row = next(line for line in text.splitlines() if line.startswith("| RA-QAGC |"))
    assert docs.main(["--root", str(tmp_path), "tables", "--check"]) == 0  # now current
    # the IQM of RA-QAGC's time-averaged total, edited in the record, reaches the page
    csv = tmp_path / "experiments" / "results" / "paper10_headline" / "results.csv"
    lines = csv.read_text().splitlines()
    i = next(k for k, line in enumerate(lines) if line.startswith("ra_qagc,RA-QAGC,,time_avg.total_mbps,"))
    cells = lines[i].split(",")
    cells[6] = "12.3456"
    lines[i] = ",".join(cells)
    csv.write_text("\n".join(lines) + "\n")
    assert docs.main(["--root", str(tmp_path), "tables", "--check"]) == 1
    docs.main(["--root", str(tmp_path), "tables"])
    new_row = next(line for line in page.read_text().splitlines() if line.startswith("| RA-QAGC |"))
    assert new_row != row and "| 12.35 [" in new_row


def test_a_region_without_a_generator_or_a_record_is_one_line_and_exit_2(tmp_path, capsys):
    page = copy_tree(tmp_path)
    page.write_text("<!-- generated:no_such_table -->\n<!-- /generated -->\n")
    assert docs.main(["--root", str(tmp_path), "tables"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: docs/page.md: generated region 'no_such_table' has no generator") and err.count("\n") == 1
    page.write_text("<!-- generated:deep-alpha -->\n<!-- /generated -->\n")  # its report is not in this root
    assert docs.main(["--root", str(tmp_path), "tables"]) == 2
    assert "experiments/results/deep_alpha/results.md: no such committed report" in capsys.readouterr().err


def test_a_region_inside_a_code_block_is_an_example_and_left_alone(tmp_path):
    page = copy_tree(tmp_path)
    example = "```markdown\n<!-- generated:NAME -->\nwritten by NAME\n<!-- /generated -->\n```\n"
    page.write_text(example)
    assert docs.fill(example, tmp_path) == example and docs.stale_regions(tmp_path) == {}


def test_the_configuration_reference_has_every_field_of_every_schema_with_its_comment():
    from rl_uav.experiment.configs import SCHEMAS, EvalConfig
    from rl_uav.learners import LEARNERS
    from rl_uav.planners import PLANNERS

    text = docs.config_reference(ROOT)
    for group, cls in SCHEMAS.items():
        section = text.split(f"### `{group}`", 1)[1].split("\n### ", 1)[0]
        for f in dataclasses.fields(cls):
            assert f"| `{f.name}` |" in section, f"{group}.{f.name} missing"
    for name, algo in {**LEARNERS, **PLANNERS}.items():
        section = text.split(f"#### `algo={name}`", 1)[1].split("\n#### ", 1)[0]
        assert all(f"| `{f.name}` |" in section for f in dataclasses.fields(algo.config_class)), name
    # a default and the code's own comments, the one at the end of the line and the block above
    assert "| `fading_draws` | `int` | `32` |  | greedy rollouts (one fading draw each) |" in text
    # where an algorithm's YAML sets another value than its schema, the reference shows what a run gets
    import yaml
    from rl_uav.learners import DQNConfig

    dqn_yaml = yaml.safe_load((ROOT / "conf" / "algo" / "dqn.yaml").read_text())
    differs = [k for k, v in dqn_yaml.items() if k in {f.name for f in dataclasses.fields(DQNConfig)} and v != getattr(DQNConfig(), k)]
    assert differs, "conf/algo/dqn.yaml sets no value of its own"
    dqn = text.split("#### `algo=dqn`", 1)[1].split("\n#### ", 1)[0]
    for key in differs:
        row = next(line for line in dqn.splitlines() if line.startswith(f"| `{key}` |"))
        assert row.split("|")[4].strip() == f"`{dqn_yaml[key]}`", row
    starts = docs.field_comments(EvalConfig)["starts"]
    assert starts.startswith("distinct start deployments, drawn from start_seed") and "averages over 8" in starts
    assert "`paper_mobile`" in text.split("### `scenario`", 1)[1].split("\n### ", 1)[0]  # the group's options in conf/


def test_the_readme_is_a_front_door():
    readme = (ROOT / "README.md").read_text()
    assert len(readme.splitlines()) <= 250
    assert "python3 -m venv .venv && . .venv/bin/activate && pip install torch==2.13.0 && pip install -e . && python -m rl_uav.train +algo=iql" in readme
    assert "bash .ci/run" in readme and "python -m rl_uav.benchmark" in readme
    for link in re.findall(r"\]\(((?:docs|experiments)/[^)#]+)", readme):
        assert (ROOT / link).is_file(), f"README links to {link}, which does not exist"


def pages():
    return [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]


def prose(text: str) -> str:
    """A page without its generated regions and code blocks: what a person typed."""
    text = docs.REGION.sub("", text)
    return "".join(docs.FENCE.split(text)[::2])


# a scratch folder, a developer machine's path, or the developers' notes beside the checkout (a user has none)
OUTSIDE = re.compile(r"/tmp/|/work/|\.\./sh[a]red")


def test_no_page_points_outside_the_repository():
    for page in pages():
        assert not OUTSIDE.search(page.read_text()), page


@pytest.mark.parametrize("page", ["README.md", *sorted(str(p.relative_to(ROOT)) for p in (ROOT / "docs" / "findings").glob("*.md"))])
def test_no_typed_table_of_result_figures(page):
    # a table row a person typed holds no decimal figure: results come from the generators
    typed = [line for line in prose((ROOT / page).read_text()).splitlines()
             if line.startswith("|") and re.search(r"(?<![\w.])\d+\.\d+(?![\w.])", line)]
    assert not typed, typed


def test_every_committed_result_folder_has_its_reproduce_script_and_a_findings_page():
    findings = "".join(p.read_text() for p in (ROOT / "docs").rglob("*.md"))
    folders = sorted(p.name for p in RESULTS.iterdir() if p.is_dir())
    assert folders
    for name in folders:
        script = ROOT / "experiments" / "reproduce" / f"{name}.sh"
        assert script.is_file(), f"experiments/results/{name}/ has no experiments/reproduce/{name}.sh"
        assert f"experiments/results/{name}" in script.read_text()
        assert subprocess.run(["bash", "-n", str(script)]).returncode == 0
        assert f"experiments/results/{name}/" in findings or f"{name}.sh" in findings, f"no page reads experiments/results/{name}/"


def test_experiment_scripts_share_code_through_the_package_not_sys_path():
    scripts = sorted((ROOT / "experiments").rglob("*.py"))
    assert {p.parent.name for p in scripts} == {"reproduce", "bench", "studies", "integrations"}
    for script in scripts:
        assert "sys.path" not in script.read_text(), script


def test_rebuild_run_composes_a_job_from_its_overrides(tmp_path):
    from rl_uav.experiment.rebuild import rebuild_run
    from rl_uav.learners import IQL

    (tmp_path / ".hydra").mkdir()
    (tmp_path / ".hydra" / "overrides.yaml").write_text(
        "- +algo=iql\n- scenario.num_users=20\n- scenario.horizon=4\n- graph=grid\n- graph.cache_dir=null\n- seed=3\n")
    cfg, task, learner = rebuild_run(tmp_path)
    assert isinstance(learner, IQL) and int(cfg.seed) == 3
    assert task.scenario.cfg.num_users == 20 and task.scenario.cfg.horizon == 4


def test_the_site_builds_strict(tmp_path):
    pytest.importorskip("mkdocs")
    pytest.importorskip("material")
    out = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(tmp_path / "site")],
                         cwd=ROOT, capture_output=True, text=True, env={"NO_MKDOCS_2_WARNING": "1", "PATH": "/usr/bin:/bin"})
    assert out.returncode == 0, out.stderr[-2000:]
    assert (tmp_path / "site" / "reference" / "configuration" / "index.html").is_file()


def test_every_slow_entry_names_a_test_that_exists():
    # the slow tier is one list (tests/conftest.py); a renamed or deleted test must leave it too
    import ast

    from tests.conftest import SLOW

    defined = {node.name for path in (ROOT / "tests").glob("test_*.py") for node in ast.walk(ast.parse(path.read_text()))
               if isinstance(node, ast.FunctionDef) and node.name.startswith("test_")}
    assert not [s for s in SLOW if s.split("[")[0] not in defined]
    assert len(set(SLOW)) == len(SLOW)


def test_every_reproduce_script_asks_the_comparison_for_parts_it_has(monkeypatch, tmp_path):
    # the scripts' paper_comparison.py calls parse and name real parts (run_part is stubbed: nothing trains)
    import importlib.util
    import shlex

    spec = importlib.util.spec_from_file_location("paper_comparison", ROOT / "experiments" / "reproduce" / "paper_comparison.py")
    pc = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(pc)
    asked = []
    monkeypatch.setattr(pc, "run_part", lambda name, overrides, args: asked.append(name) or 0)
    monkeypatch.chdir(tmp_path)  # the scripts' scratch folders are relative: none lands in the checkout
    calls = 0
    for script in sorted((ROOT / "experiments" / "reproduce").glob("*.sh")):
        for line in script.read_text().replace("\\\n", " ").splitlines():
            if "paper_comparison.py" not in line or line.lstrip().startswith("#"):
                continue
            argv = shlex.split(line.split("paper_comparison.py", 1)[1].replace("$scheme", "igcvis"))
            asked.clear()
            assert pc.main([*argv, "--no-report"]) == 0, (script.name, argv)
            parts = argv[argv.index("--parts") + 1:]
            parts = parts[:next((i for i, a in enumerate(parts) if a.startswith("--")), len(parts))]
            assert sorted(asked) == sorted(parts), (script.name, parts, asked)
            calls += 1
    assert calls >= 10


@pytest.mark.parametrize("page", sorted(p.name for p in (ROOT / "docs" / "findings").glob("*.md") if p.name != "index.md"))
def test_a_findings_page_states_its_question_protocol_answer_and_limits(page):
    headings = [line for line in (ROOT / "docs" / "findings" / page).read_text().splitlines() if line.startswith("## ")]
    assert [h for h in headings if h in ("## Question", "## Protocol", "## Answer", "## Limits")] == \
        ["## Question", "## Protocol", "## Answer", "## Limits"], headings
