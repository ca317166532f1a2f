"""The return circuit on the light-rail service (examples/stray-current): the audit closes
with the earth's losses, the rail potential table and the stray current figures agree with
each other and with the vehicles table, an insulated system has neither, and bad earthing
input exits 2 naming its key."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

import railwatt
from conftest import EXAMPLES, absolute_infrastructure
from test_report import Page, browser  # noqa: F401  (the browser fixture)

SCENARIO = EXAMPLES / "stray-current" / "scenario.toml"


@pytest.fixture(scope="module")
def leaky(tmp_path_factory):
    res = railwatt.Scenario.load(SCENARIO).run(progress=False)
    out = res.write(tmp_path_factory.mktemp("stray") / "out")
    return res, out


def test_the_audit_closes_with_the_earth_losses(leaky):
    res, _ = leaky
    e = res.summary["energy_kwh"]
    assert e["earth_losses"] > 0.0
    lhs = e["substations_out"] - e["substations_in"]
    rhs = e["pantograph_in"] - e["regen_to_line"] + e["conductor_losses"] + e["substation_losses"] + e["earth_losses"]
    assert abs(lhs - rhs) < 1e-9 * lhs
    # The vehicles' rail potential is recorded, against earth: both signs occur.
    v = res.vehicles.rail_potential_v
    assert v.max() > 1.0 and v.min() < -1.0


def test_the_rail_potential_table_holds_the_extremes(leaky):
    res, out = leaky
    rail = pd.read_parquet(out / "rail_potential.parquet")
    assert list(rail.columns) == ["track", "s_m", "min_v", "max_v"]
    assert (rail.min_v <= rail.max_v).all()
    rp = res.summary["rail_potential"]
    assert rail.max_v.max() == pytest.approx(rp["max_v"]) and rail.min_v.min() == pytest.approx(rp["min_v"])
    # Every 10 m of every electrified track: t2 is 4000 m long.
    t2 = rail[rail.track == "t2"].s_m.to_numpy()
    assert np.all(np.isin(np.arange(0.0, 4001.0, 10.0), t2))
    # Where a vehicle stood exactly on a position, its rail potential lies in the envelope.
    veh = res.vehicles.merge(rail, on=["track", "s_m"])
    assert len(veh) > 0
    assert (veh.rail_potential_v <= veh.max_v + 1e-9).all() and (veh.rail_potential_v >= veh.min_v - 1e-9).all()
    assert rp["exceedance_count"] == 0 and rp["limits"][-1] == {"duration_s": None, "limit_v": 120.0}
    # The report draws the envelope.
    assert 'id="fig-rail_potential"' in (out / "report.html").read_text(encoding="utf-8")


def test_the_stray_current_figures_agree(leaky):
    res, _ = leaky
    sc = res.summary["stray_current"]
    hours = res.summary["steps"] * res.summary["time_step_s"] / 3600.0
    assert sc["charge_ah"] == pytest.approx(sc["mean_a"] * hours)
    km = sc["length_m"] / 1e3
    assert sc["mean_ma_per_m"] == pytest.approx(sc["mean_a"] / sc["length_m"] * 1e3)
    assert sc["ah_per_km_per_day"] == pytest.approx(sc["charge_ah"] / km * 24.0 / hours)
    assert sum(t["mean_a"] for t in sc["tracks"].values()) == pytest.approx(sc["mean_a"])
    assert 0.0 < sc["mean_a"] <= sc["max_a"]


def test_the_stray_current_table_gives_the_summary_over_time(leaky):
    res, out = leaky
    stray = pd.read_parquet(out / "stray_current.parquet")
    assert list(stray.columns) == ["time_s", "track", "stray_current_a"]
    sc = res.summary["stray_current"]
    # One row per recorded step (every step here) and leaking track.
    assert set(stray.track) == set(sc["tracks"])
    assert len(stray) == res.summary["steps"] * len(sc["tracks"])
    assert (stray.stray_current_a >= 0.0).all()
    total = stray.groupby("time_s").stray_current_a.sum()
    assert total.mean() == pytest.approx(sc["mean_a"], rel=1e-9)
    assert total.max() == pytest.approx(sc["max_a"], rel=1e-12)
    per_track = stray.groupby("track").stray_current_a.mean()
    for track, figures in sc["tracks"].items():
        assert per_track[track] == pytest.approx(figures["mean_a"], rel=1e-9)
    assert 'id="fig-stray_current"' in (out / "report.html").read_text(encoding="utf-8")


def test_an_insulated_system_has_no_rail_potential_table(tmp_path):
    text = absolute_infrastructure(SCENARIO.read_text(encoding="utf-8"))
    path = tmp_path / "insulated.toml"
    path.write_text(text.replace("rail_earth_s_per_km = 0.5", "rail_earth_s_per_km = 0"), encoding="utf-8")
    res = railwatt.Scenario.load(path).run(progress=False)
    assert res.rail_potential is None and res.stray_current is None
    assert "stray_current" not in res.summary and "rail_potential" not in res.summary
    assert res.summary["energy_kwh"]["earth_losses"] == 0.0
    # Against the reference rail (the return at PS1): 0 there.
    s = res.substations
    assert (s.loc[s.substation == "PS1", "rail_potential_v"] == 0.0).all()
    assert (s.earthing_current_a == 0.0).all()


@pytest.mark.parametrize(
    ("replace", "key", "words"),
    [
        ("rail_earth_s_per_km = -0.5", "supply.rail_earth_s_per_km", "conductance to earth"),
        (
            'internal_ohm = 0.033\n\n[[supply.substations]]\nid = "PS2"',
            "supply.substations.PS1.earthing",
            "unknown earthing",
        ),
    ],
)
def test_bad_earthing_input_exits_2_naming_its_key(run_cli, tmp_path, replace, key, words):
    text = absolute_infrastructure(SCENARIO.read_text(encoding="utf-8"))
    if replace.startswith("rail_earth"):
        text = text.replace("rail_earth_s_per_km = 0.5", replace)
    else:
        text = text.replace(
            replace, replace.replace("internal_ohm = 0.033\n", 'internal_ohm = 0.033\nearthing = "grounded"\n'), 1
        )
    path = tmp_path / "bad.toml"
    path.write_text(text, encoding="utf-8")
    code, _, err = run_cli("run", str(path), "--out", str(tmp_path / "out"), "--quiet")
    assert code == 2, err
    assert "Traceback" not in err
    assert key in err and words in err, err
    assert not (tmp_path / "out").exists()


def test_a_limiter_on_no_track_exits_2_naming_it(run_cli, tmp_path):
    text = absolute_infrastructure(SCENARIO.read_text(encoding="utf-8"))
    text += '\n[[supply.voltage_limiters]]\nid = "VL9"\ntrack = "nowhere"\npos_m = 10\nthreshold_v = 120\nohm = 0.01\n'
    path = tmp_path / "bad.toml"
    path.write_text(text, encoding="utf-8")
    code, _, err = run_cli("run", str(path), "--out", str(tmp_path / "out"), "--quiet")
    assert code == 2, err
    assert "supply.voltage_limiters.VL9" in err and "nowhere" in err, err


def test_rail_pieces_keep_the_worst_of_each_piece():
    from railwatt.report import rail_pieces

    s = np.arange(0.0, 101.0, 10.0)  # 11 positions
    lo = -np.linspace(0.0, 5.0, 11)
    hi = np.array([1.0, 2.0, 9.0, 1.0, 0.0, 0.0, 0.0, 3.0, 0.0, 0.0, 0.0])
    pieces = rail_pieces(s, lo, hi, 3)
    assert [p[:2] for p in pieces] == [[0.0, 30.0], [30.0, 70.0], [70.0, 100.0]]
    # Positions 0-2: +9 V; 3-6: -3 V (the lowest, larger than +1 V); 7-10: -5 V.
    assert [p[2] for p in pieces] == [9.0, -3.0, -5.0]
    assert len(rail_pieces(s, lo, hi, 50)) == 11


@pytest.mark.browser
def test_the_map_colours_by_rail_potential(leaky, browser):  # noqa: F811
    """The report's rail potential view: tracks in pieces coloured by the run's worst rail
    potential there, vehicles by the rail potential under them, and back."""
    res, out = leaky
    p = Page(browser, out / "report.html")
    try:
        assert p.js("() => document.querySelector('.rail-pieces').getAttribute('visibility')") == "hidden"
        p.page.select_option("#rw-colour", "r")
        assert p.js("() => document.querySelector('.rail-pieces').getAttribute('visibility')") == "visible"
        assert "rail potential" in p.js("() => document.querySelector('#rw-legend').textContent")
        worst = p.js(
            "() => Array.from(document.querySelectorAll('#rw-map polyline.rail-piece')).map(l => Number(l.getAttribute('data-rail-v')))"
        )
        rail = res.rail_potential
        # The worst piece is the run's rail potential of largest magnitude.
        top = max(rail.max_v.max(), -rail.min_v.min())
        assert max(abs(w) for w in worst) == pytest.approx(top, abs=0.05)
        # A vehicle's colour follows the rail potential under it: at a frame where one is
        # well above earth, it is reddish; where one is well below, bluish.
        shown = np.array(p.js("() => JSON.parse(document.getElementById('rw-data').textContent).times"))
        v = res.vehicles[res.vehicles.time_s.isin(shown)]
        for sign, channel in ((1.0, 0), (-1.0, 2)):
            row = v.loc[(sign * v.rail_potential_v).idxmax()]
            frame = int(np.searchsorted(shown, row.time_s))
            p.set_slider(frame)
            fill = p.js(
                "(id) => document.querySelector(`#rw-map circle.vehicle[data-vehicle=\"${id}\"]`).getAttribute('fill')",
                str(row.vehicle),
            )
            rgb = [int(x) for x in fill[4:-1].split(",")]
            assert rgb[channel] > rgb[2 - channel] + 40, (sign, fill)
        p.page.select_option("#rw-colour", "u")
        assert p.js("() => document.querySelector('.rail-pieces').getAttribute('visibility')") == "hidden"
        assert p.errors == []
    finally:
        p.page.close()


def test_the_return_circuits_tables_are_read_back_and_written_as_csv(leaky, tmp_path):
    res, out = leaky
    back = railwatt.Results.read(out)
    assert set(back.tables()) == {"vehicles", "substations", "windows", "rail_potential", "stray_current"}
    for name in ("rail_potential", "stray_current"):
        pd.testing.assert_frame_equal(back.tables()[name], res.tables()[name], check_categorical=False)
    csv_dir = res.write(tmp_path / "csv", csv=True)
    stray = pd.read_csv(csv_dir / "stray_current.csv")
    assert np.allclose(stray.stray_current_a, res.stray_current.stray_current_a, rtol=1e-15)
    assert (csv_dir / "rail_potential.csv").is_file() and not (csv_dir / "windows.csv").exists()
