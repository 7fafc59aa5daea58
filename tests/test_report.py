"""The report's table from saved results.json files: grouping, statistics, names."""

import json
import statistics

import pytest

from rl_uav.reporting.tables import collect, markdown, scheme_name, summary_rows

KEYS = ("total_mbps", "priority_mbps", "utility", "outage_fraction", "jain")


def fake(tmp_path, name, algo, graph, seed, total, train_seconds=1.0):
    d = tmp_path / name
    d.mkdir(parents=True)
    part = {k: 0.0 for k in KEYS} | {"total_mbps": total, "priority_mbps": total / 4, "per_user_mbps": [total]}
    (d / "results.json").write_text(json.dumps({"algo": algo, "graph": graph, "seed": seed, "time_avg": part, "final": part,
                                                "train_seconds": train_seconds}))


def test_report_groups_by_scheme_with_mean_and_sample_std(tmp_path):
    totals = {"iql/ra_qagc": [60.0, 70.0, 80.0], "static/random": [30.0, 34.0], "iql/grid": [50.0]}
    for key, values in totals.items():
        algo, graph = key.split("/")
        for s, v in enumerate(values):
            fake(tmp_path, f"{algo}-{graph}-{s}", algo, graph, s, v)
    rows = {(r["algo"], r["graph"]): r for r in summary_rows(collect(tmp_path))}
    assert set(rows) == {("iql", "ra_qagc"), ("static", "random"), ("iql", "grid")}
    ra = rows["iql", "ra_qagc"]
    assert ra["runs"] == 3 and ra["scheme"] == "RA-QAGC"
    assert ra["final.total_mbps"] == pytest.approx(70.0) and ra["final.total_mbps.std"] == pytest.approx(10.0)
    assert rows["static", "random"]["final.total_mbps.std"] == pytest.approx(statistics.stdev([30.0, 34.0]))
    assert rows["iql", "grid"]["final.total_mbps.std"] == 0.0 and rows["iql", "grid"]["scheme"] == "extra: iql on grid"
    table = markdown(list(rows.values()))
    assert "| RA-QAGC | iql | ra_qagc | 3 | 70.00 ± 10.00 |" in table


def test_scheme_names_follow_the_paper():
    assert scheme_name("iql", "kmeans") == "GC-km" and scheme_name("iql", "snr") == "GC-SNRP"
    assert scheme_name("static", "kmeans_static") == "K-means" and scheme_name("static", "random") == "Random"
    assert scheme_name("static", "kmeans") == "extra: static on kmeans"  # the snapped-centroid row is not the paper's K-means
