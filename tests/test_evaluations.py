"""The kernel's trailing windows (docs/evaluations.md) against an independent pandas
``rolling`` computation on a recorded run of the benchmark's double-track line, and the
verdicts of the report: a substation loaded past its duty class fails, one below passes."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest

from railwatt.results import Results
from railwatt.scenario import Scenario

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def double_track(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The benchmark's generated line, 2 h of service, every step recorded."""
    out = tmp_path_factory.mktemp("double-track")
    subprocess.run(
        [sys.executable, str(ROOT / "benches" / "gen_double_track.py"), "--out-dir", str(out), "--hours", "2"],
        check=True,
        capture_output=True,
    )
    return out / "scenario.toml"


def _rated(scenario: Path, ratings: dict[str, str]) -> Path:
    """A copy of the scenario with `ratings` (substation id: TOML lines) added to substations."""
    text = scenario.read_text(encoding="utf-8")
    for sid, lines in ratings.items():
        text, n = re.subn(rf'(id = "{sid}"\n)', rf"\1{lines}\n", text)
        assert n == 1, sid
    path = scenario.with_name(f"rated-{len(ratings)}.toml")
    path.write_text(text, encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def rated_run(double_track: Path) -> Results:
    # SS2 far below its load, SS3 far above it; both class VI.
    scenario = _rated(
        double_track,
        {"SS2": 'rated_current_a = 20\nduty_class = "VI"', "SS3": 'rated_current_a = 100000\nduty_class = "VI"'},
    )
    return Scenario.load(scenario).run(progress=False)


def _windows(summary: dict[str, Any], sid: str) -> dict[float, dict[str, Any]]:
    return {w["window_s"]: w for w in summary["evaluations"]["substations"][sid]["windows"]}


def test_kernel_windows_match_pandas_rolling(rated_run: Results) -> None:
    summary = rated_run.summary
    dt = summary["time_step_s"]
    checked = 0
    for sid, rows in rated_run.substations.groupby("substation", sort=False):
        rows = rows.sort_values("time_s")
        assert len(rows) == summary["steps"], "every step is recorded"
        current = rows["current_a"].clip(lower=0.0).reset_index(drop=True)
        power = rows["power_w"].reset_index(drop=True)
        times = rows["time_s"].to_numpy()
        for window_s, w in _windows(summary, str(sid)).items():
            n = int(round(window_s / dt))
            if n > len(rows):
                assert w["status"] in ("longer_than_run", "whole_run")
                continue
            assert w["status"] == "evaluated"
            mean = current.rolling(n).mean()
            rms = np.sqrt((current**2).rolling(n).mean())
            mean_power = power.rolling(n).mean()
            scale = max(float(current.max()), 1.0)
            assert w["max_mean_current_a"] == pytest.approx(mean.max(), abs=1e-9 * scale)
            assert w["max_rms_current_a"] == pytest.approx(rms.max(), abs=1e-9 * scale)
            assert w["max_mean_power_w"] == pytest.approx(mean_power.max(), rel=1e-9, abs=1e-3)
            # The time of the highest mean is where pandas finds it (ties aside: check the value there).
            at = int(np.searchsorted(times, w["max_mean_current_at_s"] - 1e-9))
            assert mean[at] == pytest.approx(mean.max(), abs=1e-9 * scale)
            checked += 1
    assert checked >= 10
    # A reversible substation's inverter current, apart.
    inverting = [sid for sid, s in summary["evaluations"]["substations"].items() if s["reversible"]]
    assert inverting
    for sid in inverting:
        rows = rated_run.substations[rated_run.substations["substation"] == sid].sort_values("time_s")
        back = (-rows["current_a"]).clip(lower=0.0).reset_index(drop=True)
        for w in summary["evaluations"]["substations"][sid]["inverter_windows"]:
            n = int(round(w["window_s"] / dt))
            if n <= len(rows):
                assert w["max_mean_current_a"] == pytest.approx(back.rolling(n).mean().max(), abs=1e-6)
                assert w["max_rms_current_a"] == pytest.approx(np.sqrt((back**2).rolling(n).mean().max()), abs=1e-6)


def test_windows_table_matches_pandas_rolling(rated_run: Results) -> None:
    windows = rated_run.windows
    assert windows is not None
    dt = rated_run.summary["time_step_s"]
    sub = rated_run.substations
    for (sid, window_s), rows in windows[windows["conductor"] == 0].groupby(["element", "window_s"]):
        n = int(round(window_s / dt))
        s = sub[sub["substation"] == sid].sort_values("time_s")
        rolling = s.assign(i=s["current_a"].clip(lower=0.0))["i"].rolling(n).mean()
        expected = pd.Series(rolling.to_numpy(), index=s["time_s"].to_numpy())
        got = rows.set_index("time_s")["mean_current_a"]
        assert np.allclose(got.to_numpy(), expected.reindex(got.index).to_numpy(), rtol=1e-9, atol=1e-6)
    # The conductors' sampled series reach at most the highest window of the summary.
    evaluated = rated_run.summary["evaluations"]["conductors"]
    for (cid, window_s), rows in windows[windows["conductor"] == 1].groupby(["element", "window_s"]):
        w = next(x for x in evaluated[cid]["windows"] if x["window_s"] == window_s)
        assert rows["rms_current_a"].max() <= w["max_rms_current_a"] * (1 + 1e-9) + 1e-9
    # Every conductor's rms in the table is at most its peak.
    conductors = rated_run.summary["evaluations"]["conductors"]
    assert conductors, "sections and links are evaluated"
    cw = windows[windows["conductor"] == 1]
    peak = cw["element"].astype(str).map(lambda c: conductors[c]["peak_current_a"])
    assert (cw["rms_current_a"] <= peak * (1 + 1e-12) + 1e-9).all()


def test_a_substation_past_its_class_fails_and_the_report_shows_it(rated_run: Results, tmp_path: Path) -> None:
    subs = rated_run.summary["evaluations"]["substations"]
    assert subs["SS2"]["pass"] is False
    assert subs["SS3"]["pass"] is True
    assert subs["SS1"]["pass"] is None
    # SS2 fails on its continuous window: its highest hourly mean is far above 20 A.
    cont = next(w for w in subs["SS2"]["windows"] if w["continuous"])
    assert cont["ratio"] == pytest.approx(cont["max_mean_current_a"] / 20.0)
    assert cont["pass"] is False
    out = rated_run.write(tmp_path / "out")
    assert (out / "windows.parquet").is_file()
    page = (out / "report.html").read_text(encoding="utf-8")
    verdicts = page[page.index('id="verdicts"') : page.index('id="animation"')]
    ss2 = re.search(r"<tr><td>substation</td><td>SS2</td>.*?</tr>", verdicts)
    ss3 = re.search(r"<tr><td>substation</td><td>SS3</td>.*?</tr>", verdicts)
    assert ss2 is not None and ss2.group(0).endswith("<td>FAIL</td></tr>")
    assert ss3 is not None and ss3.group(0).endswith("<td>pass</td></tr>")
    back = Results.read(out)
    assert back.windows is not None and rated_run.windows is not None
    assert len(back.windows) == len(rated_run.windows)
