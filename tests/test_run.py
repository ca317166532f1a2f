"""`railwatt run` and the Python API on the shipped examples: the reference paper's figures, the
energy audit, and bad scenarios."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pandas as pd
import pytest

import railwatt
from conftest import EXAMPLES


@pytest.fixture(scope="module")
def trivial():
    return railwatt.Scenario.load(EXAMPLES / "paper-trivial" / "scenario.toml").run(progress=False)


@pytest.fixture(scope="module")
def lightrail():
    return railwatt.Scenario.load(EXAMPLES / "paper-lightrail" / "scenario.toml").run(progress=False)


def test_trivial_track_changes_at_160_and_340_s(trivial):
    v = trivial.vehicles
    # S = 20 m/s * t over tracks of 3200, 3600, 3000 m: the boundaries are at 160 and 340 s.
    assert v.loc[v.track == "t5", "time_s"].max() < 160
    assert v.loc[v.track == "t2", "time_s"].min() == 160
    assert v.loc[v.track == "t2", "time_s"].max() < 340
    assert v.loc[v.track == "t3", "time_s"].min() == 340
    np.testing.assert_allclose(v.path_m, 20.0 * v.time_s)
    # s is local to the track: S minus the pass-over point {0, 3200, 6800}.
    # (Id columns are categoricals: `.map` maps their categories, so map the text.)
    offset = v.track.astype(str).map({"t5": 0.0, "t2": 3200.0, "t3": 6800.0})
    np.testing.assert_allclose(v.s_m, v.path_m - offset)
    assert list(v.leg.unique()) == [0, 1, 2]


def test_trivial_electrical_power_from_the_vehicle_model(trivial):
    v = trivial.vehicles
    # Level track at constant 20 m/s: F = Davis(20 m/s); P = F v / eta + P_aux.
    davis_n = 1228.0 + 35.28 * 20 + 4.71 * 20**2
    expected_w = davis_n * 20 / 0.8 + 35e3
    np.testing.assert_allclose(v.elec_power_w, expected_w, rtol=1e-9)
    # Voltage times current is the line power.
    np.testing.assert_allclose(v.pantograph_voltage_v * v.line_current_a, v.line_power_w, rtol=1e-9)


def test_trivial_voltage_matches_an_independent_nodal_solution(trivial):
    """At t = 160 s the vehicle is at PS2 (the t5/t2 junction). Solve the four-substation
    ladder independently: nodes at 0, 3200, 6800 and 9800 m, each with a substation
    (790 V behind 33 mOhm), joined by the line (contact + return per km); the vehicle a
    constant-power load at node 2, by fixed-point iteration on its current."""
    v = trivial.vehicles
    row = v[v.time_s == 160].iloc[0]
    assert row.path_m == pytest.approx(3200.0)
    expected = _ladder_voltage([3.2, 3.6, 3.0], sources=[0, 1, 2, 3], load_node=1, power_w=row.line_power_w)
    assert row.pantograph_voltage_v == pytest.approx(expected, abs=1e-6)


@pytest.mark.parametrize("name", ["trivial", "lightrail"])
def test_audit_closes(name, request):
    res = request.getfixturevalue(name)
    s = res.summary
    assert s["balance_error_rel"] < 1e-6
    e = s["energy_kwh"]
    lhs = e["substations_out"] - e["substations_in"]
    rhs = e["pantograph_in"] - e["regen_to_line"] + e["conductor_losses"] + e["substation_losses"]
    assert lhs == pytest.approx(rhs, rel=1e-6)
    # The substations table integrates to the same energy.
    dt = s["time_step_s"]
    assert (res.substations.power_w.clip(lower=0).sum() * dt / 3.6e6) == pytest.approx(e["substations_out"], rel=1e-9)
    for column in res.vehicles.select_dtypes("number"):
        assert np.isfinite(res.vehicles[column]).all(), column


def test_lightrail_shows_the_papers_fig5(lightrail):
    v = lightrail.vehicles
    v1 = v[v.vehicle == "V1"]
    v2 = v[v.vehicle == "V2"]
    on_t2_1 = v1[v1.track == "t2"]
    on_t2_2 = v2[v2.track == "t2"]
    # V1 enters section 2 at about 40 km/h, V2 about 30 s later at 80 km/h.
    assert on_t2_1.speed_mps.iloc[0] * 3.6 == pytest.approx(40, abs=2)
    assert on_t2_2.speed_mps.iloc[0] * 3.6 == pytest.approx(80, abs=1)
    assert on_t2_2.time_s.iloc[0] - on_t2_1.time_s.iloc[0] == pytest.approx(30, abs=5)
    # About 700 V during V1's acceleration (before the climb starts at 1450 m).
    accel = on_t2_1[(on_t2_1.accel_mps2 > 0.1) & (on_t2_1.s_m < 1450)]
    assert len(accel) > 10
    assert 680 < accel.pantograph_voltage_v.min() < 760
    # Both climbing (30 per mille from 1450 to 3100 m): well under 600 V, never under 500 V.
    climb_1 = on_t2_1[(on_t2_1.s_m > 1450) & (on_t2_1.s_m < 3100)]
    climb_2 = on_t2_2[(on_t2_2.s_m > 1450) & (on_t2_2.s_m < 3100)]
    both = sorted(set(climb_1.time_s) & set(climb_2.time_s))
    assert len(both) > 20
    u_both = v[v.time_s.isin(both) & (v.track == "t2")].pantograph_voltage_v
    assert u_both.min() < 590
    supplied = v[v.pantograph_voltage_v > 0]
    assert supplied.pantograph_voltage_v.min() >= 500
    assert lightrail.summary["time_below_umin1_s"] == {"V1": 0.0, "V2": 0.0}


def test_cli_run_writes_all_files(run_cli, tmp_path):
    out = tmp_path / "res"
    code, stdout, stderr = run_cli("run", str(EXAMPLES / "paper-trivial" / "scenario.toml"), "--out", str(out), "--csv")
    assert code == 0, stderr
    for name in ["vehicles.parquet", "substations.parquet", "summary.json", "report.html", "vehicles.csv"]:
        assert (out / name).exists(), name
    summary = json.loads((out / "summary.json").read_text())
    assert summary["balance_error_rel"] < 1e-6
    assert "audit closes" in stdout
    v = pd.read_parquet(out / "vehicles.parquet")
    assert set(v.columns) >= {"time_s", "vehicle", "track", "s_m", "path_m", "speed_mps", "pantograph_voltage_v"}


def _scenario_variant(tmp_path, replace: dict[str, str], example: str = "paper-trivial"):
    src = EXAMPLES / example
    for f in src.iterdir():
        shutil.copy(f, tmp_path / f.name)
    path = tmp_path / "scenario.toml"
    text = path.read_text()
    for old, new in replace.items():
        assert old in text, old
        text = text.replace(old, new)
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    "replace, expected",
    [
        ({'tracks = ["t5", "t2", "t3"]': 'tracks = ["t5", "t9", "t3"]'}, "t9"),
        ({'tracks = ["t5", "t2", "t3"]': 'tracks = ["t5", "t3"]'}, "t5"),
        ({"mass_t = 70": "mass_t = 0"}, "vehicles.tram.mass_t"),
        ({"power_kw = 720": "power_kw = 0"}, "vehicles.tram.power_kw"),
        ({'ocp = "PS3"': 'ocp = "PS9"'}, "PS9"),
        ({"return_ohm_per_km = 0.018": "return_ohm_per_km = -0.018"}, "supply.return_ohm_per_km"),
        ({"system_v = 750": "system_v = 700"}, "supply.system_v"),
        ({"duration_s = 490": "duraton_s = 490"}, "duraton_s"),
        (
            {
                'internal_ohm = 0.033\n\n[[supply.substations]]\nid = "PS2"': 'internal_ohm = -1\n\n[[supply.substations]]\nid = "PS2"'
            },
            "internal_ohm",
        ),
    ],
)
def test_bad_scenarios_exit_2_naming_the_key(run_cli, tmp_path, replace, expected):
    path = _scenario_variant(tmp_path, replace)
    code, stdout, stderr = run_cli("run", str(path), "--out", str(tmp_path / "out"))
    assert code == 2, stderr
    assert expected in stderr
    assert "Traceback" not in stderr
    assert not (tmp_path / "out").exists()


def test_stop_beyond_the_path_end(run_cli, tmp_path):
    path = _scenario_variant(
        tmp_path,
        {'motion = { mode = "constant_speed", speed_mps = 20 }': 'motion = { mode = "dynamic", stops_m = [12000] }'},
    )
    code, _, stderr = run_cli("run", str(path), "--out", str(tmp_path / "out"))
    assert code == 2
    assert "stops" in stderr and "Traceback" not in stderr


def test_electrified_track_without_voltage_is_an_error(run_cli, tmp_path):
    path = _scenario_variant(tmp_path, {})
    railml = tmp_path / "trivial.railml"
    railml.write_text(
        railml.read_text().replace('id="ec2" pos="0" type="overhead" voltage="750"', 'id="ec2" pos="0" type="overhead"')
    )
    code, _, stderr = run_cli("run", str(path), "--out", str(tmp_path / "out"))
    assert code == 2
    assert "t2" in stderr and "line_voltage_v" in stderr


def test_substation_out_of_service_lowers_the_voltage(tmp_path):
    path = _scenario_variant(tmp_path, {'ocp = "PS2"\n': 'ocp = "PS2"\nin_service = false\n'})
    base = railwatt.Scenario.load(EXAMPLES / "paper-trivial" / "scenario.toml").run(progress=False)
    outage = railwatt.Scenario.load(path).run(progress=False)
    at = lambda r: r.vehicles[r.vehicles.time_s == 160].pantograph_voltage_v.iloc[0]  # noqa: E731
    assert at(outage) < at(base) - 5
    ps2 = outage.substations[outage.substations.substation == "PS2"]
    assert (ps2.current_a == 0).all()


def test_auxiliary_power_by_season(tmp_path):
    path = _scenario_variant(
        tmp_path,
        {
            "aux_power_kw = 35": "aux_power_kw_by_season = { summer = 60, winter = 48 }",
            "duration_s = 490": 'duration_s = 100\nseason = "summer"',
        },
    )
    res = railwatt.Scenario.load(path).run(progress=False)
    davis_n = 1228.0 + 35.28 * 20 + 4.71 * 20**2
    np.testing.assert_allclose(res.vehicles.elec_power_w, davis_n * 20 / 0.8 + 60e3, rtol=1e-9)


def test_seasonal_table_without_season_is_an_error(run_cli, tmp_path):
    path = _scenario_variant(tmp_path, {"aux_power_kw = 35": "aux_power_kw_by_season = { summer = 60 }"})
    code, _, stderr = run_cli("run", str(path), "--out", str(tmp_path / "out"))
    assert code == 2
    assert "scenario.season" in stderr


@pytest.mark.parametrize("a_large", [650.0, 325.0])
def test_gradient_and_curve_resistance_on_track_t4(tmp_path, a_large):
    """Track t4 (the reference paper's railML example): 900 m radius and 5 per mille for its first
    400 m. At a constant 10 m/s the power follows Davis + gradient + Roeckl's curve
    resistance, with the scenario's coefficients."""
    curve = (
        f"\n[curve_resistance]\nthreshold_m = 300\na_large_permille_m = {a_large}\nb_large_m = 55\n"
        "a_small_permille_m = 500\nb_small_m = 30\n"
    )
    path = _scenario_variant(
        tmp_path,
        {
            'route = { tracks = ["t1", "t2", "t4", "t6"] }\nmotion = { mode = "dynamic" }\ndeparture_s = 78': 'route = { tracks = ["t4"] }\nmotion = { mode = "constant_speed", speed_mps = 10 }\ndeparture_s = 0'
            + curve,
            'route = { tracks = ["t1", "t2", "t3", "t5"] }': 'route = { tracks = ["t5"] }',
        },
        example="paper-lightrail",
    )
    res = railwatt.Scenario.load(path).run(progress=False)
    v2 = res.vehicles[(res.vehicles.vehicle == "V2") & (res.vehicles.s_m > 50) & (res.vehicles.s_m < 390)]
    assert len(v2) > 20
    m_kg, g, v = 55e3, 9.80665, 10.0  # standard gravity
    davis = 1132.0 + 27.7 * v + 4.71 * v**2
    grade = m_kg * g * (5.0 + a_large / (900 - 55)) / 1000
    expected = (davis + grade) * v / 0.8 + 35e3
    np.testing.assert_allclose(v2.elec_power_w, expected, rtol=1e-6)


@pytest.mark.parametrize("every, rows", [(10, 49), (0, 0)])
def test_record_every_n_steps_or_summary_only(tmp_path, every, rows):
    path = _scenario_variant(tmp_path, {"duration_s = 490": f"duration_s = 490\nrecord_every = {every}"})
    res = railwatt.Scenario.load(path).run(progress=False)
    assert len(res.vehicles) == rows
    if rows:
        assert list(res.vehicles.time_s[:2]) == [10.0, 20.0]
    # The audit is kept over every step, recorded or not.
    full = railwatt.Scenario.load(EXAMPLES / "paper-trivial" / "scenario.toml").run(progress=False)
    assert res.summary["energy_kwh"]["substations_out"] == pytest.approx(
        full.summary["energy_kwh"]["substations_out"], rel=1e-12
    )
    out = res.write(tmp_path / "out")
    assert (out / "summary.json").exists()


def _ladder_voltage(spans_km, sources, load_node, power_w, r_km=0.149, ri=0.033, u0=790.0):
    """Independent nodal solution of a chain of nodes joined by line spans, substations
    (u0 behind ri) at `sources`, a constant-power load at `load_node`."""
    n = len(spans_km) + 1
    g = np.zeros((n, n))
    for i, length in enumerate(spans_km):
        c = 1.0 / (r_km * length)
        g[i, i] += c
        g[i + 1, i + 1] += c
        g[i, i + 1] -= c
        g[i + 1, i] -= c
    for k in sources:
        g[k, k] += 1.0 / ri
    u = np.full(n, u0)
    for _ in range(200):
        inject = np.zeros(n)
        for k in sources:
            inject[k] += u0 / ri
        inject[load_node] -= power_w / u[load_node]
        u = np.linalg.solve(g, inject)
    return u[load_node]


@pytest.mark.parametrize("how", ["railml", "scenario"])
def test_insulated_section_separates_the_supply(tmp_path, how):
    """An insulated section where t2 begins (in railML) or an insulator there (in the
    scenario) cuts t2 off from t5 and PS2: a vehicle 200 m into t2 is fed only from PS3
    (3400 m ahead) and PS4 (3000 m beyond)."""
    if how == "scenario":
        path = _scenario_variant(
            tmp_path,
            {
                '[[supply.substations]]\nid = "PS1"': '[[supply.insulators]]\ntrack = "t2"\npos_m = 0\n\n[[supply.substations]]\nid = "PS1"'
            },
        )
    else:
        path = _scenario_variant(tmp_path, {})
        railml = tmp_path / "trivial.railml"
        railml.write_text(
            railml.read_text().replace(
                'id="ec2" pos="0" type="overhead"', 'id="ec2" pos="0" type="overhead" isolatedSection="true"'
            )
        )
    res = railwatt.Scenario.load(path).run(progress=False)
    row = res.vehicles[res.vehicles.time_s == 170].iloc[0]
    assert (row.track, row.s_m) == ("t2", 200.0)
    expected = _ladder_voltage([3.4, 3.0], sources=[1, 2], load_node=0, power_w=row.line_power_w)
    assert row.pantograph_voltage_v == pytest.approx(expected, abs=1e-6)
    # PS1 and PS2 feed nothing while the vehicle is beyond the cut.
    later = res.substations[(res.substations.time_s > 165) & res.substations.substation.isin(["PS1", "PS2"])]
    assert (later.current_a.abs() < 1e-6).all()


def test_reversible_substations_take_braking_energy_back(tmp_path, lightrail):
    text_old = "internal_ohm = 0.033\n"
    path = _scenario_variant(tmp_path, {}, example="paper-lightrail")
    path.write_text(path.read_text().replace(text_old, text_old + 'kind = "reversible"\n'))
    res = railwatt.Scenario.load(path).run(progress=False)
    e, e0 = res.summary["energy_kwh"], lightrail.summary["energy_kwh"]
    assert e0["substations_in"] == 0.0
    assert e["substations_in"] > 0.5
    # What the substations take back is no longer burnt in the braking resistors.
    assert e["braking_resistor"] < e0["braking_resistor"] - 0.5
    assert e["regen_to_line"] > e0["regen_to_line"]
    assert res.summary["balance_error_rel"] < 1e-6
    assert (res.substations.current_a < -1).any()


def test_services_at_a_headway_in_both_directions(tmp_path):
    service = """
[[services]]
id = "L1"
vehicle = "tram"
route = { from_ocp = "PS1", to_ocp = "PS6" }
motion = { mode = "dynamic", stop_at_ocps = ["PS2", "PS3", "PS4"], dwell_s = 20 }
first_departure_s = 0
last_departure_s = 600
headway_s = 300
both_directions = true
return_offset_s = 60
"""
    path = _scenario_variant(tmp_path, {}, example="paper-lightrail")
    text = path.read_text()
    text = text[: text.index("[[trains]]")] + service
    path.write_text(text)
    res = railwatt.Scenario.load(path).run(progress=False)
    v = res.vehicles
    ids = sorted(v.vehicle.unique())
    assert ids == sorted(["L1-1", "L1-2", "L1-3", "L1-return-1", "L1-return-2", "L1-return-3"])
    vehicles = res.summary["vehicles"]
    assert [vehicles[f"L1-{k}"]["departure_s"] for k in (1, 2, 3)] == [0, 300, 600]
    assert [vehicles[f"L1-return-{k}"]["departure_s"] for k in (1, 2, 3)] == [60, 360, 660]
    # Outbound runs start on t1 at 0 m; return runs start at the far end of t5 and run down.
    first = v[v.vehicle == "L1-return-1"].iloc[0]
    assert first.track == "t5" and first.s_m < 1800
    # Every run stops at PS3 (t2 at 4000 m outbound, 0 m of t3): standing still there.
    out = v[v.vehicle == "L1-1"]
    assert (out[(out.path_m - 5200).abs() < 0.05].speed_mps == 0).sum() >= 15
    assert all(vehicles[r]["finished"] for r in vehicles)
    assert res.summary["balance_error_rel"] < 1e-6


def test_unwritable_results_folder_exits_2(run_cli, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    code, _, stderr = run_cli(
        "run", str(EXAMPLES / "paper-trivial" / "scenario.toml"), "--out", str(blocker / "res"), "--quiet"
    )
    assert code == 2
    assert "Traceback" not in stderr


def test_ctrl_c_during_a_run_stops_it_at_the_next_progress_call(tmp_path):
    """The run releases the GIL between progress calls and looks for Ctrl-C at each: a
    SIGINT that arrives while the kernel runs (sent by another thread after the third call)
    stops the run at a following call, not at its end."""
    import os
    import signal
    import subprocess
    import sys
    import threading

    from conftest import ROOT

    gen = ROOT / "benches" / "gen_double_track.py"
    subprocess.run(
        [sys.executable, str(gen), "--out-dir", str(tmp_path), "--hours", "1"], check=True, capture_output=True
    )
    handle = railwatt.Scenario.load(tmp_path / "scenario.toml")._handle
    seen: list[float] = []
    third, ended = threading.Event(), threading.Event()

    def send() -> None:
        if third.wait(60) and not ended.is_set():
            os.kill(os.getpid(), signal.SIGINT)

    sender = threading.Thread(target=send)
    sender.start()

    def progress(fraction: float) -> None:
        seen.append(fraction)
        if len(seen) == 3:
            third.set()

    try:
        with pytest.raises(KeyboardInterrupt):
            handle.run(progress)
    finally:
        ended.set()
        third.set()
        sender.join()
    assert 3 <= len(seen) <= 5 and seen[-1] < 0.5, seen
