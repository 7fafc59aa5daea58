"""NaN and infinity are refused in every numeric field of every config group: the cases
are generated from the registered schemas, so a field added later is covered too."""

import dataclasses
import math
import typing

import pytest

from rl_uav.errors import ConfigError
from rl_uav.experiment.configs import SCHEMAS
from rl_uav.learners import LEARNERS
from rl_uav.planners import PLANNERS

BAD = [float("nan"), float("inf"), float("-inf")]


def config_classes() -> dict[str, type]:
    """prefix -> schema: every group's, and each algorithm's under ``algo``."""
    out = dict(SCHEMAS)
    out.update({f"algo:{name}": algo.config_class for name, algo in {**LEARNERS, **PLANNERS}.items()})
    return out


def is_numeric(annotation) -> bool:
    """int or float, possibly optional (``float | None``)."""
    args = typing.get_args(annotation) or (annotation,)
    return any(a in (int, float) for a in args) and bool not in args


def numeric_fields() -> list[tuple[str, type, str]]:
    cases = []
    for prefix, cls in config_classes().items():
        hints = typing.get_type_hints(cls)
        cases += [(prefix, cls, f.name) for f in dataclasses.fields(cls) if is_numeric(hints[f.name])]
    return cases


def validate(cls, prefix: str, config):
    group = prefix.split(":")[0]
    if group == "graph":
        return config.validate(3, prefix=group)  # the graph's check needs the fleet size
    return config.validate(prefix=group)


def test_the_generated_cases_cover_every_group():
    groups = {prefix.split(":")[0] for prefix, _, _ in numeric_fields()}
    assert groups == {"scenario", "channel", "eval", "graph", "train", "algo"}  # logger has no number
    assert len(numeric_fields()) > 60


@pytest.mark.parametrize("prefix, cls, name", numeric_fields(), ids=lambda v: v if isinstance(v, str) else "")
def test_every_numeric_field_refuses_nan_and_infinity(prefix, cls, name):
    validate(cls, prefix, cls())  # the defaults pass
    field = f"{prefix.split(':')[0]}.{name}"
    for value in BAD:
        with pytest.raises(ConfigError) as err:
            validate(cls, prefix, dataclasses.replace(cls(), **{name: value}))
        assert err.value.field == field and "finite" in str(err.value) and len(str(err.value).splitlines()) == 1


@pytest.mark.parametrize("override, field", [
    ("channel.alpha_ol=nan", "channel.alpha_ol"),
    ("scenario.area_m=inf", "scenario.area_m"),
])
def test_non_finite_values_on_the_command_line_are_one_line_and_write_nothing(run, tmp_path, override, field):
    out = tmp_path / "run"
    r = run("rl_uav.train", "+algo=iql", override, f"hydra.run.dir={out}", cwd=tmp_path)
    assert r.returncode == 2, r.stderr[-2000:]
    assert r.stderr.strip().splitlines() == [f"error: {field} must be a finite number, got {float(override.split('=')[1])!r}"]
    assert not (out / "results.json").exists() and not (out / "checkpoints").exists() and not list(out.glob("tb*"))


def test_a_malformed_seed_in_a_sweep_is_one_line(run, tmp_path):
    # the top-level seed has no schema to type it; a sweep's malformed value fails its job in one line
    r = run("rl_uav.train", "+algo=static", "seed=x", f"hydra.run.dir={tmp_path / 'run'}", cwd=tmp_path)
    assert r.returncode == 2 and r.stderr.strip().splitlines() == ["error: seed must be a whole number in [0, 9223372036854775807], got 'x'"]
    from rl_uav.errors import check_seed

    for bad in (-1, 1.5, True, "3", float("nan")):
        with pytest.raises(ConfigError, match="^seed "):
            check_seed(bad)
    assert check_seed(7) == 7


@pytest.mark.parametrize("positions", ["abc", "[[1,nan],[3,4],[5,6]]"])
def test_a_malformed_deployment_is_one_line(run, tmp_path, positions):
    r = run("rl_uav.evaluate", f"positions={positions}", f"hydra.run.dir={tmp_path}", cwd=tmp_path)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and r.stderr.startswith("error: positions "), r.stderr[-2000:]


@pytest.mark.parametrize("positions", ["abc", 3, [[1, 2], [3]], [[1, math.nan], [3, 4], [5, 6]], [["a", "b"], [1, 2], [3, 4]],
                                       [[1, 2], [3, 4], [5, math.inf]], [[1, 2], [3, 4]]])
def test_every_malformed_deployment_is_refused_naming_positions(positions):
    from rl_uav.experiment.evaluation import check_positions
    from rl_uav.physics import ScenarioConfig, make_scenario

    scenario = make_scenario(ScenarioConfig(num_users=10, seed=0))
    with pytest.raises(ConfigError) as err:
        check_positions(positions, scenario)
    assert err.value.field == "positions"
    assert check_positions([[1, 2], [3, 4], [5, 6]], scenario).shape == (3, 2)


def test_a_results_json_is_never_written_with_nan():
    from rl_uav.experiment.results import NonFiniteResults, check_finite_results, non_finite_paths

    results = {"time_avg": {"total_mbps": 1.0, "per_user_mbps": [0.5, math.inf]}, "final": {"total_mbps": math.nan}}
    assert non_finite_paths(results) == ["time_avg.per_user_mbps.1", "final.total_mbps"]
    with pytest.raises(NonFiniteResults, match="non-finite value at time_avg.per_user_mbps.1, final.total_mbps"):
        check_finite_results(results)
    check_finite_results({"time_avg": {"total_mbps": 1.0}})  # finite: no error
