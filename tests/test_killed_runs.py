"""Real interruptions of `railwatt run`: SIGKILL at random moments of its write, again and
again, and two runs racing for one --out. After each kill the --out folder holds whole
results (the old ones or the new ones); what a kill left beside it is removed by the next
run, which says so on stderr.

RAILWATT_KILLS sets the number of kills (8 by default; each costs a run of the light-rail
example, a few seconds).
"""

from __future__ import annotations

import os
import random
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

from conftest import EXAMPLES
from railwatt.results import Results

SCENARIO = EXAMPLES / "paper-lightrail" / "scenario.toml"
KILLS = int(os.environ.get("RAILWATT_KILLS", "8"))
FILES = {"vehicles.parquet", "substations.parquet", "windows.parquet", "summary.json", "network.json", "report.html"}


def _start(out: Path) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "railwatt.cli", "run", str(SCENARIO), "--out", str(out), "--quiet"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )


def _beside(out: Path) -> list[str]:
    """What lies beside the results folder: its work folders, alive or left."""
    return sorted(n for n in os.listdir(out.parent) if n.startswith(f".{out.name}."))


def _wait_for_write(p: subprocess.Popen[str], out: Path, timeout_s: float = 120.0) -> float:
    """Wait until the run's work folder appears; return when (monotonic)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if any(n.startswith(f".{out.name}.writing-{_host()}-{p.pid}-") for n in _beside(out)):
            return time.monotonic()
        assert p.poll() is None, p.stderr.read() if p.stderr else ""
        time.sleep(0.002)
    raise AssertionError("the run never started writing")


def _host() -> str:
    from railwatt.outdir import _HOST

    return _HOST


def _assert_whole(out: Path) -> None:
    """The folder holds one run's complete results."""
    assert set(os.listdir(out)) == FILES
    res = Results.read(out)
    assert res.summary["status"] == "complete"
    assert res.summary["steps"] > 0 and len(res.vehicles) > 0
    assert (out / "report.html").read_text(encoding="utf-8").endswith("</body></html>")


def _write_duration_s(out: Path) -> float:
    """Run to the end once; how long its work folder existed."""
    p = _start(out)
    t0 = _wait_for_write(p, out)
    while any(f"-{p.pid}-" in n for n in _beside(out)) and p.poll() is None:
        time.sleep(0.002)
    t1 = time.monotonic()
    assert p.wait(timeout=120) == 0, p.stderr.read() if p.stderr else ""
    return t1 - t0


def test_kills_during_the_write_leave_whole_results_and_the_next_run_cleans(tmp_path: Path) -> None:
    out = tmp_path / "out"
    # Two complete runs: the old results, and the time a write takes here (the shorter:
    # the first may be slowed by cold caches).
    write_s = min(_write_duration_s(out), _write_duration_s(out))
    _assert_whole(out)
    rng = random.Random(7)
    killed = left = 0
    for _ in range(KILLS):
        p = _start(out)
        _wait_for_write(p, out)
        time.sleep(rng.uniform(0.0, write_s))
        p.send_signal(signal.SIGKILL)
        p.wait()
        killed += p.returncode == -signal.SIGKILL
        # At every moment the target holds whole results, the old or the new.
        _assert_whole(out)
        # Only this run's folders are left: the one before it was cleaned at its start.
        debris = _beside(out)
        assert all(f"-{p.pid}-" in n for n in debris), debris
        left += len(debris)
    assert killed >= KILLS // 2  # most kills hit the write, not the end of the run
    debris = _beside(out)
    p = _start(out)
    _, err = p.communicate(timeout=300)
    assert p.returncode == 0, err
    assert _beside(out) == []
    _assert_whole(out)
    for name in debris:
        assert f"removed {name} (" in err, err
    print(f"\n{killed} of {KILLS} kills during the write; {left} left a folder; the last run removed {len(debris)}")


#: Races started until the two writes overlap.
RACE_TRIES = 5


def test_two_runs_racing_for_one_out(tmp_path: Path) -> None:
    out = tmp_path / "out"
    # First into no folder, then over existing results; each until the two writes overlap
    # (both work folders exist at one moment), which a loaded machine may need a few tries
    # to give, every try checked.
    for existing in (False, True):
        for _attempt in range(RACE_TRIES):
            if not existing:
                shutil.rmtree(out, ignore_errors=True)
            runs = [_start(out), _start(out)]
            most = 0
            while any(p.poll() is None for p in runs):
                most = max(most, sum(".writing-" in n for n in _beside(out)))
                time.sleep(0.002)
            for p in runs:
                _, err = p.communicate(timeout=300)
                assert p.returncode == 0, err
                assert "warning" not in err, err
            assert _beside(out) == []
            _assert_whole(out)
            if most == 2:
                break
        assert most == 2, f"the two writes never overlapped in {RACE_TRIES} tries (existing results: {existing})"
