//! Record: an [`Observer`] of the kernel's steps that keeps the columns of the results
//! tables (every `record_every` steps), the energy audit and the statistics (every step),
//! and at the end maps indices back to ids once and builds the [`Summary`].
//!
//! - [`columns`]: the tables' schema, declared once;
//! - [`stats`]: the sums and extremes kept over every step;
//! - [`summary`]: the typed `summary.json`;
//! - [`network`]: the network for drawing.

pub mod columns;
pub mod evaluation;
pub mod fmu;
pub mod network;
pub mod rail;
pub mod stats;
pub mod summary;
pub mod timetable;
pub mod windows;

use std::collections::BTreeMap;

use serde_json::Value;

pub use columns::{StorageColumns, SubstationColumns, VehicleColumns, WindowColumns};
pub use summary::Summary;

use crate::build::{En50163, Simulation};
use crate::error::{Error, ErrorKind};
use crate::kernel::{Observer, RunStep, StepState, StorageHook};
use crate::supply::{Solution, SolverStats, TrainState};
use columns::{Staged, StorageRow, SubstationRow, VehicleRow};
use stats::{kwh, Audit, LineExchange, StoreStats, SubstationStats, VehicleStats};
use summary::{
    EnergyKwh, OnBoardStoreSummary, ProblemSummary, RunFailure, RunStatus, SolverSummary, VehicleSummary, VoltageAt,
    VoltageExtremes, WaysideSummary,
};

/// Everything a run produces.
#[derive(Debug, Clone)]
pub struct Output {
    pub vehicles: VehicleColumns,
    pub substations: SubstationColumns,
    /// Wayside stores (empty without any).
    pub storage: StorageColumns,
    /// Ids of the wayside stores, for `storage.storage_index`.
    pub storage_ids: Vec<String>,
    /// Trailing windows of the substations and conductors (empty without a `[supply]`).
    pub windows: WindowColumns,
    /// Ids for `windows.element_index`: the substations', then the conductors'.
    pub window_element_ids: Vec<String>,
    pub vehicle_ids: Vec<String>,
    pub track_ids: Vec<String>,
    pub substation_ids: Vec<String>,
    pub summary: Summary,
    pub network: Value,
    /// The FMU vehicles' columns of the vehicles table (`fmu_<name>`, row by row with
    /// `vehicles`; empty without FMU vehicles).
    pub fmu_columns: Vec<(String, Vec<f64>)>,
    /// The timetabled runs' times at their OCPs (empty without a `[timetable]`).
    pub timetable: timetable::TimetableTable,
    /// The rail potential's extremes along the tracks (empty where nothing connects a
    /// return to earth).
    pub rail_potential: columns::RailPotentialTable,
    /// The stray current per recorded step and leaking track (empty where nothing
    /// connects a return to earth).
    pub stray_current: columns::StrayCurrentColumns,
}

/// A run that stopped before its end: the error, and, when it failed after it had
/// started (not when interrupted), the results of every step before the failing one,
/// marked `failed` in their summary.
#[derive(Debug)]
pub struct RunError {
    pub error: Error,
    pub partial: Option<Box<Output>>,
}

impl std::fmt::Display for RunError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        self.error.fmt(f)
    }
}

impl std::error::Error for RunError {}

impl From<RunError> for Error {
    fn from(e: RunError) -> Error {
        e.error
    }
}

impl From<Error> for RunError {
    fn from(error: Error) -> RunError {
        RunError { error, partial: None }
    }
}

impl Simulation {
    /// Run the simulation and record it. `progress` gets the fraction done now and then (an
    /// estimate when the duration is open) and returns false to stop (nothing is kept then).
    pub fn run(&mut self, progress: &mut dyn FnMut(f64) -> bool) -> Result<Output, RunError> {
        self.run_with_hook(progress, None)
    }

    /// Run with a hook that sets the power of every on-board store whose strategy is
    /// `custom`, each step; the hook returns `None` to stop the run (e.g. on an error of
    /// its own). Stores with the built-in strategies never call it.
    pub fn run_with_hook(
        &mut self,
        progress: &mut dyn FnMut(f64) -> bool,
        hook: Option<&mut StorageHook>,
    ) -> Result<Output, RunError> {
        crate::kernel::check_hook(self, hook.is_some())?;
        let mut recorder = Recorder::new(self);
        let ended = crate::kernel::run(self, &mut recorder, progress, hook);
        let stats = self.electrical.as_ref().map(|e| e.network.stats());
        match ended {
            Ok(()) => Ok(recorder.finish(self, stats, None)),
            Err(error) if error.kind == ErrorKind::Interrupted => Err(error.into()),
            Err(error) => {
                let failure = RunFailure {
                    time_s: self.start_s + recorder.steps_done as f64 * self.dt_s,
                    kind: error.kind.as_str(),
                    message: error.to_string(),
                };
                let partial = recorder.finish(self, stats, Some(failure));
                Err(RunError { error, partial: Some(Box::new(partial)) })
            }
        }
    }
}

/// Most rows reserved ahead in a table (2^24: 2.2 GB of vehicle columns).
pub const MAX_RESERVED_ROWS: usize = 1 << 24;

/// Collects what a run produces, step by step.
#[derive(Debug)]
pub struct Recorder {
    vehicle_rows: Staged<VehicleColumns>,
    substation_rows: Staged<SubstationColumns>,
    storage_rows: Staged<StorageColumns>,
    window_rows: Staged<WindowColumns>,
    /// Per run: its on-board store's sums, when it has a store.
    store_stats: Vec<Option<StoreStats>>,
    /// Wayside stores' sums.
    wayside_stats: Vec<StoreStats>,
    audit: Audit,
    vehicle_stats: Vec<VehicleStats>,
    substation_stats: Vec<SubstationStats>,
    record_every: u64,
    limits: Option<En50163>,
    /// Each run's auxiliary power (W), for the audit.
    aux_power_w: Vec<f64>,
    steps_done: u64,
    evaluator: evaluation::Evaluator,
    fmu: fmu::FmuColumns,
    timetable: timetable::Tracker,
    rail: rail::RailRecorder,
}

impl Observer for Recorder {
    fn supply_network(&mut self, network: &crate::supply::SupplyNetwork) {
        self.evaluator.supply_network(network);
        self.rail.supply_network(network);
    }

    fn end_step(&mut self, state: &StepState, solution: Option<&Solution>) {
        self.steps_done = state.step;
        self.evaluator.end_step(state, solution);
        let record = self.record_every > 0 && state.step % self.record_every == 0;
        self.rail.end_step(state.time_s, solution, record);
        if record {
            self.evaluator.record_windows(state.step, self.record_every, &mut self.window_rows);
        }
        let vehicles_line_w = self.add_vehicles(state, solution, record);
        if let Some(sol) = solution {
            let line_w = self.add_wayside(state, sol, record, vehicles_line_w);
            let grid_w = self.add_substations(state, sol, record);
            self.add_balance(sol, grid_w, line_w, state.dt_s);
        }
        // Room for the rows to come, once enough steps tell how many there will be.
        if let (1024, Some(total)) = (state.step, state.planned_steps) {
            self.reserve_for(state.step, total);
        }
    }

    /// Tables that reached the limit stop the run (its rows so far are kept).
    fn failure(&mut self) -> Option<Error> {
        let rows =
            self.vehicle_rows.len() + self.substation_rows.len() + self.storage_rows.len() + self.window_rows.len();
        if rows as u64 <= crate::build::limits::MAX_RECORDED_ROWS {
            return None;
        }
        let message = format!(
            "the results tables reached the limit of 1e8 rows: set record_every above {}, or to 0 for the summary only",
            self.record_every
        );
        Some(Error::new(ErrorKind::Invalid, crate::error::Location::key("scenario.record_every"), message))
    }
}

impl Recorder {
    /// A recorder for this simulation.
    pub fn new(sim: &Simulation) -> Recorder {
        let n = sim.runs.len();
        let ns = sim.electrical.as_ref().map_or(0, |e| e.substation_ids.len());
        let store_stats = sim
            .runs
            .iter()
            .map(|r| r.storage.map(|k| &sim.storage[k].device))
            .map(|d| d.map(|d| StoreStats::new(d.soc(), d.usable_energy_j())))
            .collect();
        let wayside_stats = sim
            .storage
            .iter()
            .filter(|m| m.wayside.is_some())
            .map(|m| StoreStats::new(m.device.soc(), m.device.usable_energy_j()))
            .collect();
        Recorder {
            vehicle_rows: Staged::default(),
            substation_rows: Staged::default(),
            storage_rows: Staged::default(),
            window_rows: Staged::default(),
            store_stats,
            wayside_stats,
            audit: Audit::default(),
            vehicle_stats: vec![VehicleStats::default(); n],
            substation_stats: vec![SubstationStats::default(); ns],
            record_every: sim.record_every as u64,
            limits: sim.limits,
            aux_power_w: sim.runs.iter().map(|r| sim.vehicle_types[r.vehicle_type].vehicle.aux_power_w).collect(),
            steps_done: 0,
            evaluator: evaluation::Evaluator::new(sim),
            fmu: fmu::FmuColumns::new(sim),
            timetable: timetable::Tracker::new(sim),
            rail: rail::RailRecorder::new(sim),
        }
    }

    /// Reserve room for the rows still to come, estimated from the rows recorded so far
    /// over `steps_done` of `total_steps`: one allocation instead of repeated doubling
    /// (which copies the columns each time).
    pub fn reserve_for(&mut self, steps_done: u64, total_steps: u64) {
        if steps_done == 0 || total_steps <= steps_done {
            return;
        }
        // At most MAX_RESERVED_ROWS at once: beyond, the columns grow as they fill, so a
        // wrong estimate costs copies, never an allocation no machine can make.
        let scale = |rows: usize| {
            let estimate = rows as f64 * (total_steps - steps_done) as f64 / steps_done as f64 * 1.1;
            estimate.min(MAX_RESERVED_ROWS as f64) as usize
        };
        self.vehicle_rows.reserve(scale(self.vehicle_rows.len()));
        self.substation_rows.reserve(scale(self.substation_rows.len()));
    }

    /// The vehicles' step: audit, statistics, rows. Returns the sum of their line power (W).
    fn add_vehicles(&mut self, state: &StepState, solution: Option<&Solution>, record: bool) -> f64 {
        let (t, dt) = (state.time_s, state.dt_s);
        let mut line_sum_w = 0.0;
        for &i in &state.live {
            let rs = &state.runs[i];
            if !rs.motion.active {
                continue;
            }
            if let Some(store) = &mut self.store_stats[i] {
                store.add(&rs.store, dt);
            }
            let x = line_exchange(rs, solution);
            line_sum_w += x.line_w;
            self.audit.add_vehicle(&rs.motion, &x, rs.demand_w, rs.store_w, self.aux_power_w[i], dt);
            self.vehicle_stats[i].add(&rs.motion, &x, self.limits, t, dt);
            self.vehicle_stats[i].add_shortfall(rs.demand_w, x.line_w.max(0.0) + rs.store_w, dt);
            self.timetable.step(i, &rs.motion);
            if record {
                let soc = if self.store_stats[i].is_some() { rs.store.soc } else { 0.0 };
                self.vehicle_rows.push(vehicle_row(i, t, rs, &x, soc));
                self.fmu.push(i, &state.fmu_values[i]);
            }
        }
        line_sum_w
    }

    /// The wayside stores' step. Returns `line_sum_w` plus their line power (W, > 0 drawn).
    fn add_wayside(&mut self, state: &StepState, sol: &Solution, record: bool, mut line_sum_w: f64) -> f64 {
        let (t, dt) = (state.time_s, state.dt_s);
        for (j, w) in state.wayside.iter().enumerate() {
            let line_w = sol.trains[state.first_wayside_load + j].line_power_w;
            line_sum_w += line_w;
            self.audit.wayside_from_line_j += line_w.max(0.0) * dt;
            self.audit.wayside_to_line_j += (-line_w).max(0.0) * dt;
            let ws = &mut self.wayside_stats[j];
            ws.add(&w.store, dt);
            ws.min_voltage_v = ws.min_voltage_v.min(w.voltage_v);
            if record {
                self.storage_rows.push(StorageRow {
                    time_s: t,
                    storage_index: j as u32,
                    voltage_v: w.voltage_v,
                    power_w: w.store.link_power_w,
                    soc: w.store.soc,
                });
            }
        }
        line_sum_w
    }

    /// The substations' step. Returns the power they gave the line (W).
    fn add_substations(&mut self, state: &StepState, sol: &Solution, record: bool) -> f64 {
        let (t, dt) = (state.time_s, state.dt_s);
        let a = &mut self.audit;
        let mut grid_w = 0.0;
        for (j, s) in sol.substations.iter().enumerate() {
            grid_w += s.power_w;
            a.substations_out_j += s.power_w.max(0.0) * dt;
            a.substations_in_j += (-s.power_w).max(0.0) * dt;
            a.substation_losses_j += s.loss_w * dt;
            self.substation_stats[j].add(s.power_w, s.loss_w, s.current_a, dt);
            if record {
                self.substation_rows.push(SubstationRow {
                    time_s: t,
                    substation_index: j as u32,
                    busbar_voltage_v: s.voltage_v,
                    current_a: s.current_a,
                    power_w: s.power_w,
                    rail_potential_v: s.rail_potential_v,
                    earthing_current_a: s.earthing_current_a,
                });
            }
        }
        grid_w
    }

    /// The step's balance: grid power = pantographs and stores + all losses.
    fn add_balance(&mut self, sol: &Solution, grid_w: f64, line_sum_w: f64, dt: f64) {
        let a = &mut self.audit;
        a.conductor_losses_j += sol.conductor_loss_w * dt;
        a.earth_losses_j += sol.earth_loss_w * dt;
        let residual_w = grid_w - line_sum_w - sol.conductor_loss_w - sol.substation_loss_w - sol.earth_loss_w;
        a.worst_step_residual_w = a.worst_step_residual_w.max(residual_w.abs());
        a.residual_j += residual_w.abs() * dt;
    }

    /// Map indices back to ids and build the summary.
    pub fn finish(self, sim: &Simulation, stats: Option<SolverStats>, failure: Option<RunFailure>) -> Output {
        let vehicle_ids: Vec<String> = sim.runs.iter().map(|r| r.id.clone()).collect();
        let track_ids: Vec<String> = sim.infra.tracks.iter().map(|t| t.id.clone()).collect();
        let substation_ids: Vec<String> = sim.electrical.as_ref().map_or(Vec::new(), |e| e.substation_ids.clone());
        let mut summary = self.summary(sim, stats, &vehicle_ids, &track_ids, &substation_ids);
        if failure.is_some() {
            summary.status = RunStatus::Failed;
            summary.failure = failure;
        }
        let storage_ids = sim.storage.iter().filter(|m| m.wayside.is_some()).map(|m| m.id.clone()).collect();
        let window_element_ids = self.evaluator.element_ids(sim);
        let timetable = self.timetable.table(sim);
        let stats = &self.vehicle_stats;
        let rail = self.rail.results(sim, &track_ids);
        summary.rail_potential = rail.rail;
        summary.stray_current = rail.stray;
        summary.timetable =
            self.timetable.summary(sim, |i| (stats[i].energy_in_j, stats[i].energy_out_j, stats[i].traction_mech_j));
        Output {
            vehicles: self.vehicle_rows.finish(),
            substations: self.substation_rows.finish(),
            storage: self.storage_rows.finish(),
            storage_ids,
            windows: self.window_rows.finish(),
            window_element_ids,
            vehicle_ids,
            track_ids,
            substation_ids,
            summary,
            network: network::network_json(sim),
            fmu_columns: self.fmu.into_columns(),
            timetable,
            rail_potential: rail.table,
            stray_current: rail.stray_rows,
        }
    }

    fn summary(
        &self,
        sim: &Simulation,
        stats: Option<SolverStats>,
        vehicle_ids: &[String],
        track_ids: &[String],
        substation_ids: &[String],
    ) -> Summary {
        let per_vehicle = |f: fn(&VehicleStats) -> f64| -> BTreeMap<String, f64> {
            vehicle_ids.iter().cloned().zip(self.vehicle_stats.iter().map(f)).collect()
        };
        Summary {
            scenario: sim.name.clone(),
            status: RunStatus::Complete,
            failure: None,
            system_v: sim.system_v,
            en50163: self.limits,
            time_step_s: sim.dt_s,
            steps: self.steps_done,
            energy_kwh: self.energy_kwh(),
            balance_error_rel: self.audit.balance_error_rel(),
            voltage: self.voltage_extremes(vehicle_ids, track_ids),
            time_below_umin1_s: per_vehicle(|v| v.below_umin1_s),
            time_above_umax1_s: per_vehicle(|v| v.above_umax1_s),
            unsupplied_s: per_vehicle(|v| v.unsupplied_s),
            traction_limited_s: per_vehicle(|v| v.traction_limited_s),
            substations: substation_ids
                .iter()
                .cloned()
                .zip(self.substation_stats.iter().map(|s| s.summary()))
                .collect(),
            vehicles: vehicle_ids
                .iter()
                .enumerate()
                .map(|(i, id)| (id.clone(), self.vehicle_summary(sim, i)))
                .collect(),
            storage_vehicles: sim.runs.iter().filter(|r| r.storage.is_some()).map(|r| r.id.clone()).collect(),
            storage_balance_error_rel: self.storage_balance_error_rel(),
            wayside_storage: self.wayside_summary(sim, track_ids),
            solver: self.solver_summary(stats),
            problems: sim
                .infra
                .problems
                .iter()
                .map(ProblemSummary::from)
                .chain(sim.timetable_problems.iter().map(ProblemSummary::timetable))
                .chain(sim.problems.iter().map(ProblemSummary::from))
                .collect(),
            evaluations: self.evaluations(sim, vehicle_ids, track_ids),
            timetable: BTreeMap::new(),
            rail_potential: None,
            stray_current: None,
        }
    }

    /// Every store, on board and wayside.
    fn stores(&self) -> impl Iterator<Item = &StoreStats> {
        self.store_stats.iter().flatten().chain(&self.wayside_stats)
    }

    fn energy_kwh(&self) -> EnergyKwh {
        let a = &self.audit;
        EnergyKwh {
            substations_out: kwh(a.substations_out_j),
            substations_in: kwh(a.substations_in_j),
            substation_losses: kwh(a.substation_losses_j),
            conductor_losses: kwh(a.conductor_losses_j),
            earth_losses: kwh(a.earth_losses_j),
            pantograph_in: kwh(a.pantograph_in_j),
            regen_to_line: kwh(a.regen_to_line_j),
            braking_resistor: kwh(a.braking_resistor_j),
            regen_available: kwh(a.regen_to_line_j + a.braking_resistor_j),
            traction: kwh(a.pantograph_in_j - a.auxiliaries_j.min(a.pantograph_in_j)),
            traction_mech: kwh(a.traction_mech_j),
            electric_brake_mech: kwh(a.electric_brake_mech_j),
            friction_brake: kwh(a.friction_brake_j),
            auxiliaries: kwh(a.auxiliaries_j),
            traction_shortfall: kwh(a.traction_shortfall_j),
            storage_charged: kwh(self.stores().map(|s| s.charged_j).sum()),
            storage_discharged: kwh(self.stores().map(|s| s.discharged_j).sum()),
            storage_losses: kwh(self.stores().map(|s| s.internal_loss_j + s.converter_loss_j).sum()),
            wayside_storage_from_line: kwh(a.wayside_from_line_j),
            wayside_storage_to_line: kwh(a.wayside_to_line_j),
        }
    }

    fn storage_balance_error_rel(&self) -> f64 {
        let gross: f64 =
            self.stores().map(|s| s.charged_j).sum::<f64>() + self.stores().map(|s| s.discharged_j).sum::<f64>();
        let error_j: f64 = self.stores().map(|s| s.balance_error_j().abs()).sum();
        if gross > 0.0 {
            error_j / gross
        } else {
            0.0
        }
    }

    fn voltage_extremes(&self, vehicle_ids: &[String], track_ids: &[String]) -> VoltageExtremes {
        let mut vmin: Option<(f64, usize)> = None;
        let mut vmax: Option<(f64, usize)> = None;
        for (i, vs) in self.vehicle_stats.iter().enumerate() {
            if vs.min_v.is_finite() && vmin.is_none_or(|(v, _)| vs.min_v < v) {
                vmin = Some((vs.min_v, i));
            }
            if vs.max_v.is_finite() && vmax.is_none_or(|(v, _)| vs.max_v > v) {
                vmax = Some((vs.max_v, i));
            }
        }
        let at = |i: usize, t: f64, track: u32, s_m: f64| VoltageAt {
            vehicle: vehicle_ids[i].clone(),
            time_s: t,
            track: track_ids[track as usize].clone(),
            s_m,
        };
        let stats = &self.vehicle_stats;
        VoltageExtremes {
            min_v: vmin.map(|(v, _)| v),
            min_at: vmin.map(|(_, i)| at(i, stats[i].min_t, stats[i].min_track, stats[i].min_s)),
            max_v: vmax.map(|(v, _)| v),
            max_at: vmax.map(|(_, i)| at(i, stats[i].max_t, stats[i].max_track, stats[i].max_s)),
        }
    }

    fn vehicle_summary(&self, sim: &Simulation, i: usize) -> VehicleSummary {
        let vs = &self.vehicle_stats[i];
        let r = &sim.runs[i];
        let finite = |x: f64| if x.is_finite() { Some(x) } else { None };
        let storage = r.storage.zip(self.store_stats[i]).map(|(k, st)| OnBoardStoreSummary {
            id: sim.storage[k].id.clone(),
            kind: sim.storage[k].kind,
            energy: st.energy(),
        });
        VehicleSummary {
            storage,
            vehicle_type: sim.vehicle_types[r.vehicle_type].name.clone(),
            departure_s: r.run.departure_s(),
            active_s: vs.active_s,
            distance_m: vs.distance_m,
            path_length_m: r.path.length_m(),
            finished: r.run.is_finished(),
            energy_from_line_kwh: kwh(vs.energy_in_j),
            energy_to_line_kwh: kwh(vs.energy_out_j),
            min_voltage_v: finite(vs.min_v),
            max_voltage_v: finite(vs.max_v),
            kwh_per_km: (vs.distance_m > 0.0).then(|| kwh(vs.energy_in_j - vs.energy_out_j) / (vs.distance_m / 1e3)),
            braking_resistor_kwh: kwh(vs.resistor_j),
            traction_limited_s: vs.traction_limited_s,
            traction_shortfall_kwh: kwh(vs.shortfall_j),
        }
    }

    /// The evaluations, with the fleet's energy per vehicle-km.
    fn evaluations(&self, sim: &Simulation, vehicle_ids: &[String], track_ids: &[String]) -> summary::Evaluations {
        let mut e = self.evaluator.evaluations(sim, vehicle_ids, track_ids);
        let km: f64 = self.vehicle_stats.iter().map(|v| v.distance_m).sum::<f64>() / 1e3;
        let net_j: f64 = self.vehicle_stats.iter().map(|v| v.energy_in_j - v.energy_out_j).sum();
        e.energy = summary::FleetEnergy {
            vehicle_km: km,
            energy_per_vehicle_km_kwh: (km > 0.0).then(|| kwh(net_j) / km),
            regen_to_line_kwh: kwh(self.audit.regen_to_line_j),
            braking_resistor_kwh: kwh(self.audit.braking_resistor_j),
        };
        e
    }

    fn wayside_summary(&self, sim: &Simulation, track_ids: &[String]) -> BTreeMap<String, WaysideSummary> {
        let wayside = sim.storage.iter().filter(|m| m.wayside.is_some());
        wayside
            .zip(&self.wayside_stats)
            .map(|(m, st)| {
                let (track, pos_m, _) = m.wayside.expect("filtered");
                let summary = WaysideSummary {
                    kind: m.kind,
                    track: track_ids[track].clone(),
                    pos_m,
                    min_voltage_v: Some(st.min_voltage_v).filter(|v| v.is_finite()),
                    energy: st.energy(),
                };
                (m.id.clone(), summary)
            })
            .collect()
    }

    fn solver_summary(&self, stats: Option<SolverStats>) -> SolverSummary {
        let mut summary = SolverSummary {
            steps: self.steps_done,
            solves: None,
            iterations_mean: None,
            max_iterations: None,
            continuations: None,
            worst_step_residual_w: None,
        };
        if let Some(s) = stats {
            summary.solves = Some(s.solves);
            summary.iterations_mean = Some(if s.solves > 0 { s.iterations as f64 / s.solves as f64 } else { 0.0 });
            summary.max_iterations = Some(s.max_iterations);
            summary.continuations = Some(s.continuations);
            summary.worst_step_residual_w = Some(self.audit.worst_step_residual_w);
        }
        summary
    }
}

/// What a vehicle exchanged with the line in its step: the solved value on a supplied line.
fn line_exchange(rs: &RunStep, solution: Option<&Solution>) -> LineExchange {
    let exchange = |voltage_v, current_a, line_w, resistor_w, state| LineExchange {
        voltage_v,
        current_a,
        line_w,
        resistor_w,
        state,
        rail_potential_v: 0.0,
    };
    match (solution, rs.load) {
        (Some(sol), Some(k)) => {
            let tr = &sol.trains[k];
            let supplied = tr.state != TrainState::Unsupplied;
            LineExchange {
                rail_potential_v: if supplied { tr.rail_potential_v } else { 0.0 },
                ..exchange(tr.voltage_v, tr.current_a, tr.line_power_w, tr.resistor_power_w, tr.state)
            }
        }
        (Some(_), None) => exchange(0.0, 0.0, 0.0, 0.0, TrainState::Unsupplied),
        // No supply: the line gives what the vehicle drew beyond its store.
        (None, _) => exchange(0.0, 0.0, rs.motion.line_power_w - rs.store_w, 0.0, TrainState::Normal),
    }
}

/// Run i's row of the vehicles table.
fn vehicle_row(i: usize, t: f64, rs: &RunStep, x: &LineExchange, soc: f64) -> VehicleRow {
    let rec = &rs.motion;
    VehicleRow {
        time_s: t,
        vehicle_index: i as u32,
        track_index: rec.track,
        leg: rec.leg,
        s_m: rec.s_m,
        path_m: rec.path_m,
        speed_mps: rec.speed_mps,
        accel_mps2: rec.accel_mps2,
        tractive_force_n: rec.tractive_force_n,
        electric_brake_force_n: rec.electric_brake_force_n,
        friction_brake_force_n: rec.friction_brake_force_n,
        mech_power_w: rec.mech_power_w,
        elec_power_w: rec.elec_power_w,
        line_power_w: x.line_w,
        pantograph_voltage_v: x.voltage_v,
        line_current_a: x.current_a,
        rail_potential_v: x.rail_potential_v,
        resistor_power_w: x.resistor_w,
        storage_power_w: rs.store.link_power_w,
        soc,
    }
}
