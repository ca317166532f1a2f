"""Scenarios: load a TOML scenario, run the coupled simulation, get the results."""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from railwatt import _core

if TYPE_CHECKING:
    from railwatt.results import Results

#: A custom storage strategy: the store's state in, the store's power in W out.
StorageHook = Callable[[dict[str, Any]], float]


class Scenario:
    """A validated scenario, ready to run.

    >>> sc = Scenario.load("examples/paper-lightrail/scenario.toml")
    >>> res = sc.run()
    >>> res.summary["energy_kwh"]["substations_out"]
    """

    def __init__(self, handle: _core.Simulation, path: str) -> None:
        self._handle = handle
        self.path = path

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Scenario:
        """Read the scenario file and its railML; raise ``InputError`` naming the key or line at fault."""
        path = os.fspath(path)
        return cls(_core.Simulation(path), path)

    @property
    def name(self) -> str:
        return self._handle.name

    def run(self, progress: bool = True, storage_hook: StorageHook | None = None) -> Results:
        """Run the simulation and return a :class:`railwatt.results.Results`.

        A progress bar is drawn on an interactive terminal for runs longer than a second
        (``progress=False`` never draws it). A scenario can be run again: each run starts
        from the model as loaded.

        ``storage_hook``: a function called every step for each on-board store whose
        strategy is ``"custom"``, with a dict (``vehicle``, ``time_s``, ``soc``,
        ``demand_w``, ``speed_mps``, ``path_m``, ``max_discharge_w``, ``max_charge_w``);
        it returns the store's power at the vehicle's DC link in W (> 0 delivers to the
        vehicle, < 0 charges), clamped to the store's limits. Stores with the built-in
        strategies never call it, so they run at full speed.
        """
        from railwatt.progress import Progress

        started = time.perf_counter()
        total = 1000
        try:
            with Progress(total, "simulating") as bar:
                if not progress:
                    bar.enabled = False
                raw = self._handle.run(lambda fraction: bar.update(int(fraction * total)), storage_hook)
                bar.close()
        except Exception as e:
            # A run that failed after it started keeps the steps before the failure.
            partial = getattr(e, "partial", None)
            if partial is not None:
                e.results = _results(partial, started)  # type: ignore[attr-defined]
            raise
        return _results(raw, started)


def _results(raw: _core._RunOutput, started: float) -> Results:
    """The kernel's output as :class:`railwatt.results.Results`."""
    from railwatt.frames import frame, timetable_frame
    from railwatt.results import Results

    ids = {
        "vehicle_ids": raw["vehicle_ids"],
        "track_ids": raw["track_ids"],
        "substation_ids": raw["substation_ids"],
        "storage_ids": raw["storage_ids"],
        "window_element_ids": raw["window_element_ids"],
    }
    vehicles = frame("vehicles", raw["vehicles"], ids)
    substations = frame("substations", raw["substations"], ids)
    storage = frame("storage", raw["storage"], ids) if raw["storage_ids"] else None
    windows = frame("windows", raw["windows"], ids) if raw["window_element_ids"] else None
    summary = json.loads(raw["summary_json"])
    summary["run_time_s"] = time.perf_counter() - started
    network = json.loads(raw["network_json"])
    timetable = timetable_frame(raw["timetable"]) if raw["timetable"]["train"] else None
    rail = raw["rail_potential"]
    rail_potential = frame("rail_potential", rail, ids) if len(rail["s_m"]) else None
    stray = raw["stray_current"]
    stray_current = frame("stray_current", stray, ids) if len(stray["time_s"]) else None
    return Results(
        vehicles=vehicles,
        substations=substations,
        summary=summary,
        network=network,
        storage=storage,
        windows=windows,
        timetable=timetable,
        rail_potential=rail_potential,
        stray_current=stray_current,
    )
