"""The results tables are built from the kernel's one declaration of their columns."""

from pathlib import Path

import pandas as pd

import railwatt
from railwatt import schema

ROOT = Path(__file__).resolve().parent.parent


def test_docs_list_the_declared_columns():
    text = (ROOT / "docs" / "results.md").read_text(encoding="utf-8")
    assert text == schema.markdown(), "docs/results.md is stale: run `python -m railwatt.schema > docs/results.md`"


def test_a_run_has_every_declared_column_in_order_with_its_kind():
    res = railwatt.Scenario.load(ROOT / "examples" / "paper-trivial" / "scenario.toml").run(progress=False)
    assert list(res.vehicles.columns) == schema.columns("vehicles")
    assert list(res.substations.columns) == schema.columns("substations")
    for c in schema.schema()["vehicles"]:
        col = res.vehicles[c["name"]]
        if c["kind"] == "id":
            assert isinstance(col.dtype, pd.CategoricalDtype)
            assert pd.api.types.is_string_dtype(col.dtype.categories)
        elif c["kind"] == "count":
            assert col.dtype.kind == "i"
        else:
            assert col.dtype.kind == "f"
    brake = res.vehicles["electric_brake_force_n"] + res.vehicles["friction_brake_force_n"]
    assert (res.vehicles["brake_force_n"] == brake).all()
    # The ids are the scenario's: every vehicle row names a vehicle of the summary.
    assert set(res.vehicles["vehicle"]) <= set(res.summary["vehicles"])
