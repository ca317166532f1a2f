"""Running a study's cases on Dask distributed.

The client sends each case's key values with the scenario text and the bytes of the files
it refers to (scattered once per study, not once per case); a worker reads each distinct
infrastructure once and keeps it for every case it gets, keyed by the hash of its bytes.
Only the client writes the study's folder. A case whose run fails is a result (status
``failed``); a case whose worker died is retried by Dask, and when Dask gives up it is
reported failed without a result file, so that the next run of the study tries it again.

The client shares its cores with the workers, so a worker sends back what the client
needs in the form it needs it: the summary's JSON text as the kernel wrote it (stored as
it is) and its scalars already flattened (a row of variants.parquet).
"""

from __future__ import annotations

import hashlib
import json
import os
import time
from collections.abc import Iterator
from typing import Any

from railwatt import _core
from railwatt.errors import RailwattError
from railwatt.study.spec import Case, Inputs

#: The summary's time without supply per vehicle, by key path: ``unsupplied_s.<vehicle>``.
UNSUPPLIED = "unsupplied_s."

#: The infrastructures this worker process has read, by the sha256 of their bytes.
_INFRASTRUCTURES: dict[str, _core.Infrastructure] = {}


def _infrastructure(name: str, data: bytes) -> _core.Infrastructure:
    digest = hashlib.sha256(data).hexdigest()
    infra = _INFRASTRUCTURES.get(digest)
    if infra is None:
        infra = _INFRASTRUCTURES[digest] = _core.Infrastructure(data, name)
    return infra


def _build_and_run(
    inputs: Inputs, case: Case, infra: _core.Infrastructure, files: dict[str, bytes]
) -> _core._RunOutput:
    sim = _core.Simulation.from_parts(inputs.text, inputs.label, json.dumps(case.overrides), infra, files)
    try:
        return sim.run(None)
    finally:
        # The model may be used on its own thread only: dropped here, not by whoever holds
        # this frame later (the worker's profiler samples frames from another thread).
        del sim


def run_case(inputs: Inputs, case: Case, keep_tables: bool) -> dict[str, Any]:
    """Build and run one case (on a worker); the result the client writes: ``status``,
    ``message``, ``run_time_s``, ``summary_json`` (text, or None), ``flat`` (the
    summary's scalars by key path, or None) and ``tables`` (kept tables, or None)."""
    from railwatt.scenario import _results
    from railwatt.study import flatten

    started = time.perf_counter()
    files = {name: inputs.files[name] for name in case.files}
    try:
        infra = _infrastructure(case.files[0], files[case.files[0]])
        raw = _build_and_run(inputs, case, infra, files)
    except RailwattError as e:
        partial = getattr(e, "partial", None)
        text = partial["summary_json"] if partial is not None else None
        flat = flatten(text) if text is not None else None
        return {
            "status": "failed",
            "message": str(e),
            "summary_json": text,
            "flat": flat,
            "tables": None,
            "run_time_s": 0.0,
        }
    run_time_s = time.perf_counter() - started
    # Without kept tables only the summary goes back: its tables are not made at all.
    results = _results(raw, started) if keep_tables else None
    text = raw["summary_json"]
    flat = flatten(text)
    # The vehicles without supply, by their key path segment (as messages name them).
    unfed = {k[len(UNSUPPLIED) :]: t for k, t in flat.items() if k.startswith(UNSUPPLIED) and t > 0}
    message = ", ".join(f"{v} without supply for {t:g} s" for v, t in unfed.items())
    return {
        "status": "unfed" if unfed else "complete",
        "message": message,
        "summary_json": text,
        "flat": flat,
        "tables": results,
        "run_time_s": run_time_s,
        "worker_pid": os.getpid(),
    }


def run_cases(
    client: Any, inputs: Inputs, cases: list[Case], keep_tables: bool
) -> Iterator[tuple[Case, dict[str, Any]]]:
    """Submit every case and yield ``(case, result)`` as they finish, in any order."""
    from distributed import as_completed

    if not cases:
        return
    shared = client.scatter(inputs, broadcast=False, hash=False)
    by_key = {}
    futures = []
    for case in cases:
        # The key names the case, so that a resubmitted study reuses nothing stale.
        f = client.submit(run_case, shared, case, keep_tables, key=f"railwatt-case-{case.case_hash}", pure=False)
        by_key[f.key] = case
        futures.append(f)
    for future in as_completed(futures):
        case = by_key[future.key]
        try:
            result = future.result()
        except Exception as e:  # a worker lost more often than Dask retries, or a crash in it
            result = {
                "status": "failed",
                "message": f"the case did not finish on the cluster: {type(e).__name__}: {e}",
                "summary_json": None,
                "flat": None,
                "tables": None,
                "run_time_s": 0.0,
                "lost": True,
            }
        future.release()
        yield case, result
