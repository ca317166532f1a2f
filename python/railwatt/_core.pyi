"""Types of the compiled module `railwatt._core` (crates/railwatt-py): the PyO3 glue.

Checked against the built module by `make lint` (`python -m mypy.stubtest railwatt._core`).
"""

from collections.abc import Callable, Sequence
from typing import Any, TypedDict, final

from numpy.typing import NDArray

__version__: str

class RailwattError(Exception):
    """Base class of every railwatt error."""

    # Where the fault is, set on every error raised by the kernel.
    kind: str  # "io", "syntax", "limit", "invalid", "no_solution", "internal", "interrupted" or "hook"
    file: str | None
    line: int | None
    id: str | None
    key: str | None
    # What is wrong, without where (the exception's text says both).
    message: str
    # A run that failed after it started: its output up to the failing step (summary
    # status "failed"); absent otherwise. The same attribute is set on an exception the
    # storage hook raised.
    partial: _RunOutput

class InputError(RailwattError):
    """Bad input: a file or scenario value to fix."""

class NoSolutionError(RailwattError):
    """The electrical state has no solution."""

class InternalError(RailwattError):
    """A bug in railwatt."""

def inspect_railml(path: str, text: bool = False) -> str:
    """Read a railML file; return the inspection report as JSON text, or with ``text=True``
    as the table ``railwatt inspect`` prints."""

def route_railml(path: str, start: str, end: str, via: Sequence[str] = ..., tracks: bool = ...) -> str:
    """The route between two places (OCPs or tracks) of a railML file, as JSON text."""

def snapshot(text: str) -> str:
    """One static load flow: snapshot JSON in, result JSON out."""

def schema_json() -> str:
    """The results tables' columns (name, unit, meaning, kind) as JSON text."""

def parse_study(text: str, label: str) -> str:
    """A study file parsed and checked, as JSON text."""

def resolve_scenario(text: str, label: str, overrides_json: str) -> str:
    """Scenario text with keys set by their path: the resolved document and the files it
    refers to, as JSON text (``scenario``, ``files``)."""

def key_path(names: Sequence[str]) -> str:
    """Names joined into a key path, quoted as in TOML where they are not bare."""

def json_scalars(text: str, skip: Sequence[str]) -> dict[str, Any]:
    """Every scalar of a JSON document by its key path, in the document's order, leaving
    out arrays and the top-level keys in ``skip``; ValueError when it is not JSON."""

@final
class Infrastructure:
    """A railML infrastructure read from a file's bytes, to build scenarios on."""

    def __new__(cls, data: bytes, label: str) -> Infrastructure: ...

class _RunOutput(TypedDict):
    # Columns by name (numpy arrays of one length per table, each owning the kernel's
    # vector: nothing is copied); `<table>_index` and `track_index` are integer codes
    # into the id lists.
    vehicles: dict[str, NDArray[Any]]
    substations: dict[str, NDArray[Any]]
    storage: dict[str, NDArray[Any]]
    vehicle_ids: list[str]
    track_ids: list[str]
    substation_ids: list[str]
    storage_ids: list[str]
    windows: dict[str, NDArray[Any]]
    window_element_ids: list[str]
    summary_json: str
    network_json: str
    # Timetable columns by name: lists (None where a time is missing).
    timetable: dict[str, list[Any]]
    # Rail potential columns by name (empty where no return is connected to earth).
    rail_potential: dict[str, NDArray[Any]]
    # Stray current columns by name (empty where no return leaks to earth).
    stray_current: dict[str, NDArray[Any]]

# A pyclass: it cannot be subclassed.
@final
class Simulation:
    """A scenario built and ready to run."""

    def __new__(cls, path: str) -> Simulation: ...
    @staticmethod
    def from_parts(
        text: str, label: str, overrides_json: str, infrastructure: Infrastructure, files: dict[str, bytes]
    ) -> Simulation:
        """Build from scenario text with keys set by their path, its infrastructure, and
        the bytes of the other files it names."""
    @property
    def name(self) -> str: ...
    @property
    def planned_steps(self) -> int | None:
        """Steps the run will take, when the duration is given."""

    def run(
        self,
        progress: Callable[[float], object] | None = None,
        storage_hook: Callable[[dict[str, Any]], float] | None = None,
    ) -> _RunOutput:
        """Run it; `progress(fraction)` is called now and then. Without `storage_hook` the
        run releases the GIL, taken back only to call `progress` and see Ctrl-C (without
        `progress` either, Ctrl-C is not seen)."""

__all__ = [
    "__version__",
    "Infrastructure",
    "InputError",
    "InternalError",
    "NoSolutionError",
    "RailwattError",
    "Simulation",
    "inspect_railml",
    "json_scalars",
    "key_path",
    "parse_study",
    "resolve_scenario",
    "route_railml",
    "schema_json",
    "snapshot",
]
