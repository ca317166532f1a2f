"""Study files: grids, zips, ranges and outages made into cases, and every fault found
before anything runs, each with its file, line and key."""

from __future__ import annotations

import shutil

import pytest

from conftest import EXAMPLES
from railwatt import InputError
from railwatt.study import Study

LIGHTRAIL = EXAMPLES / "paper-lightrail"


@pytest.fixture
def folder(tmp_path):
    for f in ("lightrail.railml", "scenario.toml"):
        shutil.copy(LIGHTRAIL / f, tmp_path / f)
    return tmp_path


def _write(folder, body: str):
    path = folder / "study.toml"
    path.write_text('[study]\nbase = "scenario.toml"\n' + body)
    return path


def _fault(folder, body: str) -> str:
    with pytest.raises(InputError) as info:
        Study.load(_write(folder, body))
    return str(info.value)


def test_grid_zip_ranges_and_outages_make_the_cases_in_order(folder):
    body = (
        'outages = { substations = "pairs" }\n'
        '[[vary]]\nkey = "vehicles.tram.mass_t"\nfrom = 40\nto = 60\nstep = 10\n'
        '[[vary]]\nkey = "supply.substations.PS3.no_load_voltage_v"\nvalues = [780.0, 800.0]\n'
    )
    study = Study.load(_write(folder, body))
    cases = study.cases
    # 3 x 2 variants, each with the base case and the 15 pairs of 6 substations.
    assert len(cases) == 6 * (1 + 15)
    variants = sorted({(c.variant, c.values["vehicles.tram.mass_t"], c.values[study.keys[1]]) for c in cases})
    assert variants == [
        ("v0001", 40, 780.0),
        ("v0002", 40, 800.0),
        ("v0003", 50, 780.0),
        ("v0004", 50, 800.0),
        ("v0005", 60, 780.0),
        ("v0006", 60, 800.0),
    ]
    assert [c.outage_label for c in cases[:3]] == ["", "PS1+PS2", "PS1+PS3"]
    assert len({c.case_hash for c in cases}) == len(cases)
    zipped = Study.load(
        _write(
            folder,
            'combine = "zip"\n[[vary]]\nkey = "vehicles.tram.mass_t"\nvalues = [40, 50]\n'
            '[[vary]]\nkey = "trains.V2.departure_s"\nvalues = [60, 90]\n',
        )
    )
    assert [(c.variant, c.values["trains.V2.departure_s"]) for c in zipped.cases] == [("v0001", 60), ("v0002", 90)]


def test_explicit_outages_are_in_scenario_order(folder):
    study = Study.load(_write(folder, 'outages = { substations = [["PS3", "PS2"], ["PS5"]] }\n'))
    assert [c.outage_label for c in study.cases] == ["", "PS2+PS3", "PS5"]


def test_the_case_hash_follows_the_input(folder):
    body = '[[vary]]\nkey = "vehicles.tram.mass_t"\nvalues = [40]\n'
    first = Study.load(_write(folder, body)).cases[0].case_hash
    assert Study.load(_write(folder, body)).cases[0].case_hash == first
    # A changed byte of the railML is another input.
    railml = folder / "lightrail.railml"
    railml.write_text(railml.read_text() + "\n")
    assert Study.load(_write(folder, body)).cases[0].case_hash != first


def test_an_unknown_key_is_refused_with_its_line(folder):
    msg = _fault(folder, 'keep_tabels = true\n[[vary]]\nkey = "vehicles.tram.mass_t"\nvalues = [40]\n')
    assert "study.toml:3" in msg and "keep_tabels" in msg


def test_a_path_naming_nothing_is_refused_with_the_vary_line_and_what_there_is(folder):
    msg = _fault(folder, '\n[[vary]]\nkey = "services.L1.headway_s"\nvalues = [300, 120]\n')
    assert "study.toml:4: [[vary]] key `services.L1.headway_s`" in msg
    assert "names nothing" in msg
    assert "the scenario has scenario, supply, trains, vehicles [values 300, 120]" in msg
    msg = _fault(folder, '[[vary]]\nkey = "supply.substations.PS9.internal_ohm"\nvalues = [0.1]\n')
    assert "`supply.substations` has PS1, PS2, PS3, PS4, PS5, PS6" in msg


def test_a_value_of_the_wrong_type_is_refused_with_line_and_key(folder):
    msg = _fault(folder, '[[vary]]\nkey = "vehicles.tram.mass_t"\nvalues = ["heavy"]\n')
    assert "study.toml:3: [[vary]] key `vehicles.tram.mass_t`" in msg
    assert "invalid type" in msg and "heavy" in msg


def test_an_empty_grid_is_refused(folder):
    msg = _fault(folder, '[[vary]]\nkey = "vehicles.tram.mass_t"\nvalues = []\n')
    assert "study.toml:3" in msg and "no values" in msg


def test_every_fault_is_reported_at_once(folder):
    # A key the scenario does not know, a value of the wrong type, and values the model
    # refuses: each varied value is tried on the base scenario alone, every fault listed.
    body = (
        '[[vary]]\nkey = "vehicles.tram.mass_kg"\nvalues = [40000]\n'
        '[[vary]]\nkey = "supply.substations.PS2.internal_ohm"\nvalues = [0.03, -1.0, -2.0]\n'
        '[[vary]]\nkey = "trains.V2.departure_s"\nvalues = ["late"]\n'
    )
    msg = _fault(folder, body)
    lines = msg.splitlines()
    assert "nothing was run" in lines[0]
    assert len(lines) == 5, msg
    assert "study.toml:3: [[vary]] key `vehicles.tram.mass_kg`" in lines[1] and "unknown field `mass_kg`" in lines[1]
    assert "study.toml:6: [[vary]] key `supply.substations.PS2.internal_ohm`" in lines[2] and "[value -1.0]" in lines[2]
    assert "[value -2.0]" in lines[3]
    # The scenario's own message names the key as the study does (by id, not position).
    assert "-1 is outside the range of a resistance" in lines[2] and "substations[1]" not in msg
    assert "study.toml:9: [[vary]] key `trains.V2.departure_s`" in lines[4] and '"late"' in lines[4]


def test_faults_of_combinations_name_their_variant(folder):
    # Each value alone is good; with every substation out and no storage nothing feeds
    # the line, which the model refuses: the cases of that outage, by variant.
    body = 'outages = { substations = [["PS1", "PS2", "PS3", "PS4", "PS5", "PS6"]] }\n'
    msg = _fault(folder, body + '[[vary]]\nkey = "vehicles.tram.mass_t"\nvalues = [40, 50]\n')
    assert "every substation is out of service" in msg
    assert "v0001 (outage PS1+PS2+PS3+PS4+PS5+PS6), v0002 (outage PS1+PS2+PS3+PS4+PS5+PS6)" in msg


def test_an_outage_naming_no_substation(folder):
    msg = _fault(folder, 'outages = { substations = [["PS7"]] }\n')
    assert "study.toml:3" in msg and "PS7" in msg and "study.outages.substations" in msg


def test_the_command_line_says_what_and_where_and_exits_2(folder, run_cli):
    path = _write(folder, '[[vary]]\nkey = "vehicles.tram.mass_t"\nvalues = ["heavy"]\n')
    code, _, err = run_cli("study", str(path), "--out", str(folder / "out"))
    assert code == 2
    assert "study.toml:3" in err and "Traceback" not in err
    assert not (folder / "out").exists()


def test_a_summarys_row_holds_every_scalar_of_its_json_in_order():
    """A case's row is its summary flattened: every scalar Python's own JSON reader finds,
    under its key path, in the document's order, of the same type and value (floats bit
    for bit), without lists and without the summary's status and failure."""
    import json

    import railwatt
    from railwatt import _core
    from railwatt.study import flatten

    res = railwatt.Scenario.load(EXAMPLES / "paper-lightrail" / "scenario.toml").run(progress=False)
    summary = dict(res.summary, status="complete", odd={"PS.3": {"x": -0.5}, "list": [1, 2]})
    text = json.dumps(summary)
    expected = {}

    def walk(value, path):
        if isinstance(value, dict):
            for k, v in value.items():
                if not (not path and k in ("status", "failure")):
                    walk(v, [*path, k])
        elif not isinstance(value, list):
            expected[_core.key_path(path)] = value

    walk(json.loads(text), [])
    got = flatten(text)
    assert list(got.items()) == list(expected.items())
    assert [type(v) for v in got.values()] == [type(v) for v in expected.values()]
    assert got['odd."PS.3".x'] == -0.5 and "status" not in got and len(got) > 50
    with pytest.raises(ValueError, match="not a JSON document"):
        flatten("{")
