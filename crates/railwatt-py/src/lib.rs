//! PyO3 glue between railwatt-core and the `railwatt` Python package: conversions and
//! exception mapping only. No model logic lives here.

use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyValueError};
use pyo3::prelude::*;

use railwatt_core::error::{Error, ErrorKind};
use railwatt_core::record::columns::ColumnData;
use railwatt_core::record::{Output, RunError};

create_exception!(_core, RailwattError, PyException, "Base class of every railwatt error.");
create_exception!(_core, InputError, RailwattError, "Bad input: a file or scenario value to fix.");
create_exception!(_core, NoSolutionError, RailwattError, "The electrical state has no solution.");
create_exception!(_core, InternalError, RailwattError, "A bug in railwatt.");

/// Map a core error to the Python exception of its kind, with where it is as attributes
/// (`kind`, `file`, `line`, `id`, `key`, and `message`: the sentence without where) and
/// the full sentence as the exception's text.
fn to_py(py: Python<'_>, error: Error) -> PyErr {
    let message = error.to_string();
    let err = match error.kind {
        ErrorKind::NoSolution => NoSolutionError::new_err(message),
        ErrorKind::Internal => InternalError::new_err(message),
        ErrorKind::Interrupted => RailwattError::new_err(message),
        _ => InputError::new_err(message),
    };
    let value = err.value(py);
    let kind = error.kind.as_str();
    let loc = &error.location;
    let _ = value.setattr("kind", kind);
    let _ = value.setattr("file", loc.file.clone());
    let _ = value.setattr("line", loc.line);
    let _ = value.setattr("id", loc.id.clone());
    let _ = value.setattr("key", loc.key.clone());
    let _ = value.setattr("message", error.message.clone());
    err
}

/// Read a railML file; return the inspection report as JSON text, or with `text=True` as
/// the table `railwatt inspect` prints.
#[pyfunction]
#[pyo3(signature = (path, text=false))]
fn inspect_railml(py: Python<'_>, path: &str, text: bool) -> PyResult<String> {
    let path = path.to_string();
    py.allow_threads(move || {
        let report = railwatt_core::inspect::inspect_railml(&path)?;
        Ok(if text { report.to_string() } else { report.to_json() })
    })
    .map_err(|e| to_py(py, e))
}

/// The route between two places of a railML file, as JSON text: OCPs (ids or names) or
/// track ids (an OCP wins where a name is both), or track ids only with `tracks=True`.
#[pyfunction]
#[pyo3(signature = (path, start, end, via=Vec::new(), tracks=false))]
fn route_railml(
    py: Python<'_>,
    path: &str,
    start: &str,
    end: &str,
    via: Vec<String>,
    tracks: bool,
) -> PyResult<String> {
    use railwatt_core::network::route::Lookup;
    let (path, start, end) = (path.to_string(), start.to_string(), end.to_string());
    let lookup = if tracks { Lookup::Tracks } else { Lookup::OcpFirst };
    py.allow_threads(move || railwatt_core::inspect::route_json(&path, &start, &end, &via, lookup))
        .map_err(|e| to_py(py, e))
}

/// One static load flow: snapshot JSON in, result JSON out (see the README).
#[pyfunction]
fn snapshot(py: Python<'_>, text: &str) -> PyResult<String> {
    let text = text.to_string();
    py.allow_threads(move || railwatt_core::supply::snapshot_from_json(&text)).map_err(|e| to_py(py, e))
}

/// A study file parsed and checked, as JSON text (`base`, `combine`, `outages`,
/// `outages_line`, `keep_tables`, `vary`: `key`, `values`, `line`).
#[pyfunction]
fn parse_study(py: Python<'_>, text: &str, label: &str) -> PyResult<String> {
    let study = railwatt_core::scenario::study::parse(text, label).map_err(|e| to_py(py, e))?;
    Ok(serde_json::to_string(&study).expect("a study serialises"))
}

/// Key paths and values (JSON text of `[[key, value], ...]`) as the core takes them.
fn overrides(py: Python<'_>, json: &str) -> PyResult<Vec<(String, railwatt_core::toml::Value)>> {
    let pairs: Vec<(String, serde_json::Value)> = serde_json::from_str(json)
        .map_err(|e| InternalError::new_err(format!("overrides are JSON [[key, value], ...]: {e}")))?;
    pairs
        .into_iter()
        .map(|(key, value)| {
            let value = railwatt_core::toml::Value::try_from(&value).map_err(|e| {
                let at = railwatt_core::error::Location::key(key.as_str());
                to_py(py, Error::invalid(at, format!("{value} is not a TOML value: {e}")))
            })?;
            Ok((key, value))
        })
        .collect()
}

/// Scenario text with keys set by their path (JSON `[[key, value], ...]`): the resolved
/// document and the files it refers to, as JSON text (`scenario`, `files`).
#[pyfunction]
fn resolve_scenario(py: Python<'_>, text: &str, label: &str, overrides_json: &str) -> PyResult<String> {
    let set = overrides(py, overrides_json)?;
    let (file, doc) = railwatt_core::scenario::parse_with(text, label, &set).map_err(|e| to_py(py, e))?;
    let files = railwatt_core::scenario::referred_files(&file);
    Ok(serde_json::json!({ "scenario": doc, "files": files }).to_string())
}

/// Names joined into a key path, each quoted as in TOML where it is not bare
/// (`["substations", "PS.3", "peak_current_a"]` -> `substations."PS.3".peak_current_a`).
#[pyfunction]
fn key_path(names: Vec<String>) -> String {
    let parts: Vec<String> = names.iter().map(|n| railwatt_core::scenario::keypath::segment(n)).collect();
    parts.join(".")
}

/// Every scalar of a JSON document (a run's summary) by its key path, in the document's
/// order, leaving out arrays and the top-level keys in `skip`.
#[pyfunction]
fn json_scalars<'py>(py: Python<'py>, text: &str, skip: Vec<String>) -> PyResult<Bound<'py, pyo3::types::PyDict>> {
    use railwatt_core::scenario::keypath::{scalars, Scalar};
    let skip: Vec<&str> = skip.iter().map(String::as_str).collect();
    let items = scalars(text, &skip).map_err(|e| PyValueError::new_err(format!("not a JSON document: {e}")))?;
    let d = pyo3::types::PyDict::new(py);
    for (path, value) in items {
        match value {
            Scalar::Null => d.set_item(path, py.None())?,
            Scalar::Bool(v) => d.set_item(path, v)?,
            Scalar::Int(v) => d.set_item(path, v)?,
            Scalar::UInt(v) => d.set_item(path, v)?,
            Scalar::Float(v) => d.set_item(path, v)?,
            Scalar::Text(v) => d.set_item(path, v)?,
        }
    }
    Ok(d)
}

/// A railML infrastructure read from a file's bytes, to build scenarios on.
#[pyclass(module = "railwatt._core", frozen)]
struct Infrastructure {
    inner: railwatt_core::network::Infrastructure,
}

#[pymethods]
impl Infrastructure {
    /// Read railML bytes; `label` names them in errors.
    #[new]
    fn new(py: Python<'_>, data: &[u8], label: &str) -> PyResult<Self> {
        let (data, label) = (data.to_vec(), label.to_string());
        let inner =
            py.allow_threads(move || railwatt_core::railml::read_bytes(&data, &label)).map_err(|e| to_py(py, e))?;
        Ok(Infrastructure { inner })
    }
}

/// A scenario built and ready to run.
#[pyclass(module = "railwatt._core", unsendable)]
struct Simulation {
    inner: railwatt_core::build::Simulation,
}

#[pymethods]
impl Simulation {
    /// Read the scenario file and its railML and build the model.
    #[new]
    fn new(py: Python<'_>, path: &str) -> PyResult<Self> {
        let path = path.to_string();
        let inner =
            py.allow_threads(move || railwatt_core::build::Simulation::load(&path)).map_err(|e| to_py(py, e))?;
        Ok(Simulation { inner })
    }

    /// Build from scenario text with keys set by their path (JSON `[[key, value], ...]`),
    /// its infrastructure, and the bytes of the other files it names by the name it writes.
    #[staticmethod]
    fn from_parts(
        py: Python<'_>,
        text: &str,
        label: &str,
        overrides_json: &str,
        infrastructure: &Infrastructure,
        files: std::collections::BTreeMap<String, Vec<u8>>,
    ) -> PyResult<Self> {
        let set = overrides(py, overrides_json)?;
        let infra = infrastructure.inner.clone();
        let (text, label) = (text.to_string(), label.to_string());
        let inner = py
            .allow_threads(move || railwatt_core::build::Simulation::from_parts(&text, &label, &set, infra, &files))
            .map_err(|e| to_py(py, e))?;
        Ok(Simulation { inner })
    }

    #[getter]
    fn name(&self) -> String {
        self.inner.name.clone()
    }

    /// Steps the run will take, when the duration is given.
    #[getter]
    fn planned_steps(&self) -> Option<u64> {
        self.inner.planned_steps()
    }

    /// Run it; `progress(fraction)` is called now and then. Returns a dict of columns
    /// (numpy arrays: vehicles, substations, wayside storage), the id lists, and the
    /// summary and network as JSON text. Without a storage hook the run releases the GIL
    /// and takes it back only to call `progress` and to look for Ctrl-C.
    #[pyo3(signature = (progress=None, storage_hook=None))]
    fn run<'py>(
        &self,
        py: Python<'py>,
        progress: Option<PyObject>,
        storage_hook: Option<PyObject>,
    ) -> PyResult<Bound<'py, pyo3::types::PyDict>> {
        // Each run starts from the model as built: a scenario can be run again.
        let mut sim = self.inner.clone();
        let (result, stopped) = match (&storage_hook, &progress) {
            (Some(hook), _) => run_with_hook(py, &mut sim, progress.as_ref(), hook),
            (None, Some(cb)) => run_released(py, &mut sim, cb),
            // Nothing to call back: the run lets other Python threads go on meanwhile (a
            // Dask worker's event loop answers its scheduler during a long case).
            (None, None) => (py.allow_threads(|| sim.run(&mut |_| true)), None),
        };
        // A failure in Python (the hook raised, Ctrl-C) is that error; the kernel's own
        // is mapped. Either carries the results up to the failing step, when there are any.
        let RunError { error, partial } = match result {
            Ok(out) => return output_dict(py, out),
            Err(e) => e,
        };
        let err = stopped.unwrap_or_else(|| to_py(py, error));
        if let Some(out) = partial {
            err.value(py).setattr("partial", output_dict(py, *out)?)?;
        }
        Err(err)
    }
}

/// A run's result, and the Python error that stopped it, if one did.
type Ran = (Result<Output, RunError>, Option<PyErr>);

/// Look for Ctrl-C, then tell `progress`; an error says to stop.
fn ask(py: Python<'_>, progress: Option<&PyObject>, fraction: f64) -> PyResult<()> {
    py.check_signals()?;
    if let Some(cb) = progress {
        cb.call1(py, (fraction,))?;
    }
    Ok(())
}

/// Run with the GIL released, taken back only to call `progress` (every few hundred
/// steps): other Python threads go on meanwhile, such as the command's imports of what
/// writes the results.
fn run_released(py: Python<'_>, sim: &mut railwatt_core::build::Simulation, progress: &PyObject) -> Ran {
    let stopped: std::sync::Mutex<Option<PyErr>> = std::sync::Mutex::new(None);
    let result = py.allow_threads(|| {
        sim.run(&mut |fraction| {
            Python::with_gil(|py| match ask(py, Some(progress), fraction) {
                Ok(()) => true,
                Err(e) => {
                    *stopped.lock().unwrap_or_else(|p| p.into_inner()) = Some(e);
                    false
                }
            })
        })
    });
    (result, stopped.into_inner().unwrap_or_else(|p| p.into_inner()))
}

/// Run with the GIL held: the storage hook is called for every custom store every step.
fn run_with_hook(
    py: Python<'_>,
    sim: &mut railwatt_core::build::Simulation,
    progress: Option<&PyObject>,
    storage_hook: &PyObject,
) -> Ran {
    let stopped: std::cell::RefCell<Option<PyErr>> = std::cell::RefCell::new(None);
    let mut callback = |fraction: f64| -> bool {
        match ask(py, progress, fraction) {
            Ok(()) => true,
            Err(e) => {
                *stopped.borrow_mut() = Some(e);
                false
            }
        }
    };
    let ids: Vec<String> = sim.runs.iter().map(|r| r.id.clone()).collect();
    let mut hook = |q: &railwatt_core::kernel::HookInputs| -> Option<f64> {
        let call = || -> PyResult<f64> {
            let state = pyo3::types::PyDict::new(py);
            state.set_item("vehicle", &ids[q.run])?;
            state.set_item("time_s", q.time_s)?;
            state.set_item("soc", q.soc)?;
            state.set_item("demand_w", q.demand_w)?;
            state.set_item("speed_mps", q.speed_mps)?;
            state.set_item("path_m", q.path_m)?;
            state.set_item("max_discharge_w", q.max_discharge_w)?;
            state.set_item("max_charge_w", q.max_charge_w)?;
            storage_hook.call1(py, (state,))?.extract::<f64>(py)
        };
        match call() {
            Ok(power_w) => Some(power_w),
            Err(e) => {
                *stopped.borrow_mut() = Some(e);
                None
            }
        }
    };
    let result = sim.run_with_hook(&mut callback, Some(&mut hook));
    (result, stopped.into_inner())
}

/// A run's output as the dict `railwatt.scenario` reads: columns by kernel name (numpy
/// arrays), the id lists, and the summary and network as JSON text.
fn output_dict(py: Python<'_>, out: Output) -> PyResult<Bound<'_, pyo3::types::PyDict>> {
    let d = pyo3::types::PyDict::new(py);
    let vehicles = columns(py, out.vehicles.into_columns())?;
    // The FMU vehicles' own columns (`fmu_<name>`), beside the schema's.
    for (name, v) in out.fmu_columns {
        vehicles.set_item(name, numpy::PyArray1::from_vec(py, v))?;
    }
    d.set_item("vehicles", vehicles)?;
    d.set_item("substations", columns(py, out.substations.into_columns())?)?;
    d.set_item("storage", columns(py, out.storage.into_columns())?)?;
    d.set_item("storage_ids", out.storage_ids)?;
    d.set_item("windows", columns(py, out.windows.into_columns())?)?;
    d.set_item("window_element_ids", out.window_element_ids)?;
    d.set_item("vehicle_ids", out.vehicle_ids)?;
    d.set_item("track_ids", out.track_ids)?;
    d.set_item("substation_ids", out.substation_ids)?;
    d.set_item("summary_json", out.summary.to_json())?;
    d.set_item("network_json", out.network.to_string())?;
    let t = out.timetable;
    let tt = pyo3::types::PyDict::new(py);
    tt.set_item("train", t.train)?;
    tt.set_item("ocp", t.ocp)?;
    tt.set_item("scheduled_arrival_s", t.scheduled_arrival_s)?;
    tt.set_item("scheduled_departure_s", t.scheduled_departure_s)?;
    tt.set_item("arrival_s", t.arrival_s)?;
    tt.set_item("departure_s", t.departure_s)?;
    tt.set_item("delay_s", t.delay_s)?;
    d.set_item("timetable", tt)?;
    d.set_item("rail_potential", columns(py, out.rail_potential.into_columns())?)?;
    d.set_item("stray_current", columns(py, out.stray_current.into_columns())?)?;
    Ok(d)
}

/// A table's kernel columns as a dict of numpy arrays, by kernel name.
fn columns<'py>(
    py: Python<'py>,
    columns: Vec<(&'static str, ColumnData)>,
) -> PyResult<Bound<'py, pyo3::types::PyDict>> {
    let d = pyo3::types::PyDict::new(py);
    for (name, data) in columns {
        match data {
            ColumnData::F64(v) => d.set_item(name, numpy::PyArray1::from_vec(py, v))?,
            ColumnData::U32(v) => d.set_item(name, numpy::PyArray1::from_vec(py, v))?,
        }
    }
    Ok(d)
}

/// The results tables' columns (name, unit, meaning, kind) as JSON text.
#[pyfunction]
fn schema_json() -> String {
    serde_json::to_string(&railwatt_core::record::columns::schema()).expect("the schema serialises")
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("RailwattError", py.get_type::<RailwattError>())?;
    m.add("InputError", py.get_type::<InputError>())?;
    m.add("NoSolutionError", py.get_type::<NoSolutionError>())?;
    m.add("InternalError", py.get_type::<InternalError>())?;
    m.add_function(wrap_pyfunction!(inspect_railml, m)?)?;
    m.add_function(wrap_pyfunction!(snapshot, m)?)?;
    m.add_function(wrap_pyfunction!(route_railml, m)?)?;
    m.add_function(wrap_pyfunction!(schema_json, m)?)?;
    m.add_function(wrap_pyfunction!(parse_study, m)?)?;
    m.add_function(wrap_pyfunction!(resolve_scenario, m)?)?;
    m.add_function(wrap_pyfunction!(key_path, m)?)?;
    m.add_function(wrap_pyfunction!(json_scalars, m)?)?;
    m.add_class::<Infrastructure>()?;
    m.add_class::<Simulation>()?;
    Ok(())
}
