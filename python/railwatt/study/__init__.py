"""Studies: many variants of one scenario, with substation outages, run on Dask distributed.

>>> study = Study.load("examples/study-headway-n1/study.toml")
>>> res = study.run()                      # a LocalCluster of worker processes
>>> res.variants[["services.L1.headway_s", "outage", "voltage.min_v"]]

``run(client=...)`` takes a ``distributed.Client`` or a scheduler address
(``"tcp://host:8786"``): the same code path as the local cluster. With ``out=DIR`` each
case's result is written into ``DIR/cases/`` as it arrives, and a run into the same folder
skips the cases done (by their ``case_hash``); at the end ``DIR/variants.parquet``,
``DIR/study.json`` and ``DIR/report.html``.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import platform
import signal
import sys
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from railwatt import __version__, _core
from railwatt.errors import InputError, Interrupted
from railwatt.study import spec as _spec
from railwatt.study.store import CaseStore, write_atomic

__all__ = ["Study", "StudyResults"]


@dataclass
class StudyResults:
    """A study's results: ``variants`` one row per case (see :func:`rows`), ``study`` what
    was run (study.json), ``failed`` the ``(variant, outage)`` of failed cases."""

    variants: pd.DataFrame
    study: dict[str, Any]
    tables: dict[str, Any] = field(default_factory=dict)

    @property
    def failed(self) -> list[tuple[str, str]]:
        bad = self.variants[self.variants["status"] == "failed"]
        return list(zip(bad["variant"], bad["outage"]))

    def write(self, dir: str | os.PathLike[str]) -> Path:
        """Write variants.parquet, study.json and report.html into ``dir``, each atomically."""
        from railwatt.study.report import report_html

        target = Path(dir)
        target.mkdir(parents=True, exist_ok=True)
        write_atomic(target / "variants.parquet", lambda p: self.variants.to_parquet(p, index=False))
        write_atomic(target / "study.json", lambda p: p.write_text(json.dumps(self.study, indent=1), encoding="utf-8"))
        html = report_html(self)
        write_atomic(target / "report.html", lambda p: p.write_text(html, encoding="utf-8"))
        return target


class Study:
    """A study file, checked, with every case built once (``Study.load`` raises one
    ``InputError`` listing every fault of every case; nothing runs then)."""

    def __init__(self, spec: _spec.StudySpec) -> None:
        self._spec = spec

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Study:
        return cls(_spec.load(path))

    @property
    def cases(self) -> list[_spec.Case]:
        return list(self._spec.cases)

    @property
    def keys(self) -> list[str]:
        return list(self._spec.keys)

    def run(
        self,
        client: Any = None,
        out: str | os.PathLike[str] | None = None,
        workers: int | None = None,
        progress: bool = True,
    ) -> StudyResults:
        """Run every case not already in ``out`` and return the results (written to ``out``
        when given). ``client``: a ``distributed.Client``, a scheduler address, or None
        for a ``LocalCluster`` of ``workers`` processes (default: one per core), one
        thread each."""
        from railwatt.study.engine import run_cases

        spec = self._spec
        store = CaseStore(Path(out)) if out is not None else None
        done: dict[str, dict[str, Any]] = {}
        if store is not None:
            done = {c.case_hash: _stored(r) for c in spec.cases if (r := store.get(c.case_hash)) is not None}
        todo = [c for c in spec.cases if c.case_hash not in done]
        results: dict[str, dict[str, Any]] = dict(done)
        tables: dict[str, Any] = {}
        timing: dict[str, float] = {}
        started = time.perf_counter()
        # A study whose cases are all done needs no cluster.
        client_context = _client(client, workers, timing) if todo else contextlib.nullcontext()
        with _dask_quiet_after_ctrl_c(), client_context as c:
            ran = time.perf_counter()
            with _bar(len(spec.cases), len(done), progress) as bar, _kept_on_interrupt(store, results, spec):
                for case, result in run_cases(c, spec.inputs, todo, spec.keep_tables):
                    table = result.pop("tables", None)
                    summary_json = result.pop("summary_json", None)
                    if store is not None:
                        if table is not None:
                            table.write(store.tables_dir(case.case_hash))
                        if not result.get("lost"):
                            store.put(case.case_hash, result, summary_json)
                    if table is not None:
                        tables[case.case_hash] = table
                    results[case.case_hash] = result
                    timing["cases_s"] = timing.get("cases_s", 0.0) + result["run_time_s"]
                    bar.update(1)
                    if result["status"] == "failed":
                        bar.set_postfix_str(f"{sum(r['status'] == 'failed' for r in results.values())} failed")
            timing["run_s"] = time.perf_counter() - ran
        timing["total_s"] = time.perf_counter() - started
        res = StudyResults(variants=rows(spec, results), study=_study_json(spec, len(done), timing), tables=tables)
        if out is not None:
            res.write(out)
        return res


@contextlib.contextmanager
def _kept_on_interrupt(store: CaseStore | None, results: dict[str, Any], spec: _spec.StudySpec) -> Iterator[None]:
    """A Ctrl-C says which cases are kept (each was stored as it arrived) and how to go
    on from them; without a folder, that nothing is kept."""
    try:
        yield
    except KeyboardInterrupt:
        total = len(spec.cases)
        if store is None:
            raise Interrupted(f"{len(results)} of {total} cases were done; no results written (no folder)") from None
        raise Interrupted(
            f"{len(results)} of {total} cases are done and kept in {store.dir.absolute()}; "
            "no study tables written: run the same study into the same folder to go on from them"
        ) from None


@contextlib.contextmanager
def _dask_quiet_after_ctrl_c() -> Iterator[None]:
    """After a Ctrl-C, the client's event loop reports the waits the interrupt cut short
    (tornado's callbacks, distributed's closing connections) as errors with tracebacks:
    noise beside the study's own message of what was kept. A SIGINT handler turns logging
    off before the interrupt reaches Dask's waits, and it is turned on again once the
    cluster is closed. Only where Python's own handler is in place (the main thread,
    Ctrl-C not ignored)."""
    if threading.current_thread() is not threading.main_thread() or (
        signal.getsignal(signal.SIGINT) is not signal.default_int_handler
    ):
        yield
        return
    disabled = logging.root.manager.disable

    def on_sigint(signum: int, frame: Any) -> None:
        logging.disable(logging.CRITICAL)
        signal.default_int_handler(signum, frame)

    signal.signal(signal.SIGINT, on_sigint)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, signal.default_int_handler)
        logging.disable(disabled)


@contextlib.contextmanager
def _client(client: Any, workers: int | None, timing: dict[str, float]) -> Iterator[Any]:
    """The Dask client to run on: the one given, one connected to the address given, or
    a local cluster of worker processes (one thread each) made and closed here."""
    from distributed import Client

    if client is not None and not isinstance(client, str):
        yield client
        return
    started = time.perf_counter()
    if isinstance(client, str):
        try:
            c = Client(client, timeout=30)
        except OSError as e:
            raise InputError(f"cannot reach the Dask scheduler at {client}: {e}") from None
        timing["cluster_start_s"] = time.perf_counter() - started
        with c:
            yield c
        return
    from railwatt.study.engine import local_cluster

    with local_cluster(workers or os.cpu_count() or 1) as cluster, Client(cluster) as c:
        timing["cluster_start_s"] = time.perf_counter() - started
        yield c


@contextlib.contextmanager
def _bar(total: int, done: int, enabled: bool) -> Iterator[Any]:
    """Cases done of the total, failures and time left, on an interactive terminal only."""
    from tqdm import tqdm

    show = enabled and sys.stderr.isatty()
    with tqdm(total=total, initial=done, desc="cases", unit="case", disable=not show, file=sys.stderr) as bar:
        yield bar


def rows(spec: _spec.StudySpec, results: dict[str, dict[str, Any]]) -> pd.DataFrame:
    """One row per case in case order (variant, then outage): the varied keys by their
    key, ``variant``, ``outage``, ``case_hash``, ``status``, ``message``, then every
    scalar of the case's summary flattened with ``.`` (the summary's own ``status`` and
    ``failure`` are the row's ``status`` and ``message``)."""
    records = []
    for case in spec.cases:
        r = results[case.case_hash]
        row: dict[str, Any] = dict(case.values)
        row.update(
            variant=case.variant,
            outage=case.outage_label,
            case_hash=case.case_hash,
            status=r["status"],
            message=r["message"],
        )
        if r["flat"] is not None:
            row.update(r["flat"])
        records.append(row)
    return pd.DataFrame.from_records(records)


def _stored(result: dict[str, Any]) -> dict[str, Any]:
    """A stored case's result as a new one is held: its summary's scalars flattened."""
    summary = result.pop("summary", None)
    result["flat"] = flatten(json.dumps(summary)) if summary is not None else None
    return result


#: Summary entries that are not figures of the case: said by the row, or lists.
_NOT_FLATTENED = {"status", "failure"}


def flatten(summary_json: str) -> dict[str, Any]:
    """Every scalar of a summary (its JSON text) by its key path (``voltage.min_v``,
    ``substations.PS3.peak_current_a``, ids quoted where they are not bare), in the
    summary's order, without its lists and its own ``status`` and ``failure``."""
    return _core.json_scalars(summary_json, sorted(_NOT_FLATTENED))


def _study_json(spec: _spec.StudySpec, reused: int, timing: dict[str, float]) -> dict[str, Any]:
    import distributed

    return {
        "study": str(spec.path),
        "base": spec.inputs.label,
        "combine": spec.raw["combine"],
        "keep_tables": spec.keep_tables,
        "vary": [{"key": v["key"], "values": v["values"]} for v in spec.raw["vary"]],
        "outages": ["+".join(o) for o in spec.outages],
        "cases": len(spec.cases),
        "cases_reused": reused,
        "versions": {
            "railwatt": __version__,
            "distributed": distributed.__version__,
            "python": platform.python_version(),
        },
        "timing_s": timing,
    }
