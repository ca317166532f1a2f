"""The results tables' columns as the kernel declares them, each once: name, unit, meaning
and kind (``float``, ``count``, ``id`` with the id list it indexes, or ``sum`` of other
columns, computed where the table is made).

``docs/results.md`` is generated from here: ``python -m railwatt.schema > docs/results.md``.
"""

from __future__ import annotations

import json
from functools import cache
from typing import Any

from railwatt import _core

TABLES = ("vehicles", "substations", "storage", "windows", "timetable", "rail_potential", "stray_current")


@cache
def schema() -> dict[str, list[dict[str, Any]]]:
    """Every table's columns in table order (a dict per column)."""
    loaded: dict[str, list[dict[str, Any]]] = json.loads(_core.schema_json())
    return loaded


def columns(table: str) -> list[str]:
    """The column names of ``table`` in table order."""
    return [c["name"] for c in schema()[table]]


def id_columns(table: str) -> set[str]:
    """The columns of ``table`` that hold ids (text)."""
    return {c["name"] for c in schema()[table] if c["kind"] == "id"}


def markdown() -> str:
    """The tables' columns as Markdown, for ``docs/results.md``."""
    lines = [
        "# Results tables",
        "",
        "Generated from the kernel's column declarations (`crates/railwatt-core/src/record/columns.rs`)",
        "by `python -m railwatt.schema`; a test checks that this file is current.",
        "Each table has one row per element and recorded step (`record_every`).",
        "Id columns (the timetable's are text) are pandas categoricals of their text, dictionary-encoded",
        "in Parquet: they compare equal to strings and sort and group as text; `.map` maps their",
        "categories (`.astype(str)` gives text).",
    ]
    files = {
        "vehicles": "vehicles.parquet",
        "substations": "substations.parquet",
        "storage": "storage.parquet, only with wayside stores; on-board stores are in the vehicles table",
        "windows": "windows.parquet, only with a supply: the trailing windows of docs/evaluations.md",
        "timetable": "timetable.parquet, only with a `[timetable]`; one row per timetabled run and OCP",
        "rail_potential": "rail_potential.parquet, only where a return is connected to earth (docs/return-circuit.md); "
        "one row per position along a track, every `[supply.rail_potential] step_m` (10 m) and at every node",
        "stray_current": "stray_current.parquet, only where a return leaks to earth (docs/return-circuit.md); "
        "one row per recorded step and leaking track",
    }
    for table in TABLES:
        lines += ["", f"## `{table}` ({files[table]})", "", "| column | unit | meaning |", "|---|---|---|"]
        for c in schema()[table]:
            meaning = c["meaning"]
            if c["kind"] == "sum":
                meaning += f" (computed: {' + '.join(c['of'])})"
            lines.append(f"| `{c['name']}` | {c['unit'] or '-'} | {meaning} |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    print(markdown(), end="")
