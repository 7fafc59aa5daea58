"""Every committed table rebuilt from its records: ``python -m rl_uav.report --check ROOT``.

A report folder (one holding ``results.md``) carries its records in ``runs.jsonl.gz``
(``runs.write_archive``): every record the report read, with its config, results and
curve. ``--check`` rebuilds each folder's ``results.csv`` and ``results.md`` from that
archive alone and compares them byte for byte with the committed ones: one line per folder
that differs, exit 1; the folders without records are listed (their tables cannot be
audited until they are regenerated with the report). ``--rebuild`` rewrites each folder's
report (tables, archive, figures) from its archive.
"""

from __future__ import annotations

import sys
from pathlib import Path

from rl_uav.reporting.runs import ARCHIVE, ResultsError, collect_runs
from rl_uav.reporting.tables import markdown, summary_rows, to_csv

TABLES = ("results.csv", "results.md")


def report_folders(root: Path) -> list[Path]:
    """Every folder under ``root`` (itself included) that holds a report's results.md."""
    return sorted({p.parent for p in Path(root).rglob("results.md")})


def tables_of(archive: Path) -> dict[str, str]:
    """results.csv and results.md as the report makes them from ``archive`` alone."""
    runs = collect_runs(archive)
    rows = summary_rows(runs)
    return {"results.csv": to_csv(rows), "results.md": markdown(runs, rows) + "\n"}


def check(root: Path) -> tuple[list[Path], list[str], list[Path]]:
    """(folders checked, one line per difference, folders without records)."""
    checked, differences, unrecorded = [], [], []
    for folder in report_folders(root):
        if not (folder / ARCHIVE).is_file():
            unrecorded.append(folder)
            continue
        checked.append(folder)
        try:
            rebuilt = tables_of(folder / ARCHIVE)
        except ResultsError as e:
            differences.append(f"{folder}: its records cannot be reported ({e})")
            continue
        for name in TABLES:
            committed = (folder / name).read_text() if (folder / name).is_file() else None
            if committed != rebuilt[name]:
                where = _first_difference(committed or "", rebuilt[name])
                differences.append(f"{folder / name}: differs from its rebuild from {ARCHIVE} ({where})")
    return checked, differences, unrecorded


def _first_difference(a: str, b: str) -> str:
    la, lb = a.splitlines(), b.splitlines()
    for n, (x, y) in enumerate(zip(la, lb), 1):
        if x != y:
            return f"line {n}: {x[:60]!r} vs {y[:60]!r}"
    return f"{len(la)} lines vs {len(lb)}"


def main(mode: str, root: Path) -> int:
    if not root.is_dir():
        print(f"error: {root}: not a directory", file=sys.stderr)
        return 2
    if mode == "--rebuild":
        from rl_uav.report import write_report

        for folder in report_folders(root):
            if (folder / ARCHIVE).is_file():
                try:
                    write_report(folder, collect_runs(folder / ARCHIVE))
                except ResultsError as e:
                    print(f"error: {e}", file=sys.stderr)
                    return 2
                print(f"rebuilt {folder}")
        return 0
    checked, differences, unrecorded = check(root)
    for line in differences:
        print(line, file=sys.stderr)
    for folder in unrecorded:
        print(f"no records: {folder} (no {ARCHIVE}; regenerate it with the report to make its tables auditable)")
    print(f"{len(checked)} report folders rebuilt from their records, {len(differences)} differences; "
          f"{len(unrecorded)} without records")
    return 1 if differences else 0
