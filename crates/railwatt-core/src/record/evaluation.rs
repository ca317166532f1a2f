//! The evaluator, an [`Observer`] of every step: trailing windows of the substations'
//! currents and power and of the conductors' currents, the load duration histograms, and
//! the samples of the EN 50388 mean useful voltage per train and zone. Everything is
//! sized when it is made (docs/evaluations.md); a step allocates nothing.

use std::collections::BTreeMap;

use super::columns::{Staged, WindowColumns, WindowRow};
use super::stats::kwh;
use super::summary::{
    ConductorEvaluation, Evaluations, LoadDurationPoint, SubstationEvaluation, TrainEvaluation, WindowEvaluation,
    WindowStatus, ZoneEvaluation,
};
use super::windows::{Highest, Trailing, WindowSums};
use crate::build::evaluation::{ConductorKind, Evaluation, WindowSpec};
use crate::build::Simulation;
use crate::kernel::{Observer, StepState};
use crate::supply::{Solution, SupplyNetwork, TrainState};

/// Width of a load duration histogram's bins (A) and their number (the last takes all above).
pub const DURATION_BIN_A: f64 = 10.0;
const DURATION_BINS: usize = 4096;

/// A vehicle demands traction power when its demand exceeds its auxiliaries by this (W).
const TRACTION_FLOOR_W: f64 = 1.0;

/// Quantities of a substation's windows: rectifier current, inverter current, grid power
/// (substation j's are `3 j + RECT` ...).
const RECT: usize = 0;
const INV: usize = 1;
const POWER: usize = 2;

/// A substation's extremes and sums besides its windows.
#[derive(Debug, Clone)]
struct SubstationTrack {
    peak: [f64; 3],
    out_j: f64,
    in_j: f64,
    /// Steps per bin of rectifier current.
    duration: Vec<u32>,
}

/// Sums of pantograph voltage and of steps.
#[derive(Debug, Clone, Copy, Default)]
struct VoltageSum {
    sum_v: f64,
    steps: u64,
}

impl VoltageSum {
    fn mean(&self) -> Option<f64> {
        (self.steps > 0).then(|| self.sum_v / self.steps as f64)
    }
}

/// Watches every step and gives the `evaluations` of the summary.
#[derive(Debug, Clone)]
pub struct Evaluator {
    spec: Evaluation,
    dt_s: f64,
    substations: Vec<SubstationTrack>,
    /// Every substation's three quantities in one set of windows (one row per step, so
    /// that a step runs over contiguous memory), and this step's row.
    substation_windows: Trailing,
    substation_x: Vec<f64>,
    /// Every conductor's contact current likewise, and its peak.
    conductor_windows: Trailing,
    conductor_x: Vec<f64>,
    conductor_peak: Vec<Highest>,
    /// This step's contact currents per span and link (A), from the supply network.
    span_a: Vec<f64>,
    link_a: Vec<f64>,
    /// Per run: auxiliary power (W), voltage samples, unsupplied traction steps.
    aux_w: Vec<f64>,
    trains: Vec<VoltageSum>,
    unsupplied: Vec<u64>,
    /// Per zone and run (zone-major): voltage samples.
    zone_trains: Vec<VoltageSum>,
    zones: Vec<VoltageSum>,
    /// Per zone: this step's sum of voltages and samples (`2 z`, `2 z + 1`), the trailing
    /// study period over them, and its lowest mean.
    zone_step: Vec<f64>,
    zone_period: Option<Trailing>,
    zone_lowest: Vec<Highest>,
    last_time_s: f64,
    steps_seen: u64,
}

impl Evaluator {
    /// An evaluator for this simulation (an empty one without a `[supply]`).
    pub fn new(sim: &Simulation) -> Evaluator {
        let spec = sim.evaluation.clone();
        let lengths: Vec<usize> = spec.windows.iter().map(|w| w.steps).collect();
        let substation = SubstationTrack { peak: [0.0; 3], out_j: 0.0, in_j: 0.0, duration: vec![0; DURATION_BINS] };
        let (spans, links) =
            sim.electrical.as_ref().map_or((0, 0), |e| (e.network.spans().len(), e.network.link_count()));
        let (ns, nc, nz, nr) = (spec.substations.len(), spec.conductors.len(), spec.zones.len(), sim.runs.len());
        Evaluator {
            substations: vec![substation; ns],
            substation_windows: Trailing::new(3 * ns, &lengths),
            substation_x: vec![0.0; 3 * ns],
            conductor_windows: Trailing::new(nc, &lengths),
            conductor_x: vec![0.0; nc],
            conductor_peak: vec![Highest::default(); nc],
            span_a: vec![0.0; spans],
            link_a: vec![0.0; links],
            aux_w: sim.runs.iter().map(|r| sim.vehicle_types[r.vehicle_type].vehicle.aux_power_w).collect(),
            trains: vec![VoltageSum::default(); nr],
            unsupplied: vec![0; nr],
            zone_trains: vec![VoltageSum::default(); nz * nr],
            zones: vec![VoltageSum::default(); nz],
            zone_step: vec![0.0; 2 * nz],
            zone_period: spec.period_steps.map(|n| Trailing::new(2 * nz, &[n])),
            zone_lowest: vec![Highest::default(); nz],
            last_time_s: sim.start_s,
            steps_seen: 0,
            dt_s: sim.dt_s,
            spec,
        }
    }

    /// The mean useful voltage's samples of the step.
    fn add_trains(&mut self, state: &StepState, sol: &Solution) {
        let nr = self.trains.len();
        self.zone_step.iter_mut().for_each(|z| *z = 0.0);
        for &i in &state.live {
            let rs = &state.runs[i];
            if !rs.motion.active || rs.demand_w <= self.aux_w[i] + TRACTION_FLOOR_W {
                continue;
            }
            let supplied = rs.load.map(|k| &sol.trains[k]).filter(|t| t.state != TrainState::Unsupplied);
            let Some(tr) = supplied else {
                self.unsupplied[i] += 1;
                continue;
            };
            let u = tr.voltage_v;
            self.trains[i].sum_v += u;
            self.trains[i].steps += 1;
            let Some(z) = self.spec.zone_of_track.get(rs.motion.track as usize).copied().flatten() else { continue };
            let z = z as usize;
            for s in [&mut self.zones[z], &mut self.zone_trains[z * nr + i]] {
                s.sum_v += u;
                s.steps += 1;
            }
            self.zone_step[2 * z] += u;
            self.zone_step[2 * z + 1] += 1.0;
        }
        let t = state.time_s;
        let Some(p) = &mut self.zone_period else { return };
        p.push(&self.zone_step, t);
        if !p.full(0) {
            return;
        }
        let w = &p.windows[0];
        for (z, lowest) in self.zone_lowest.iter_mut().enumerate() {
            if w.sum[2 * z + 1] > 0.0 {
                // The lowest mean: the highest of its negative.
                lowest.offer(-w.sum[2 * z] / w.sum[2 * z + 1], t);
            }
        }
    }

    fn add_substations(&mut self, state: &StepState, sol: &Solution) {
        if self.substations.is_empty() {
            return;
        }
        let dt = state.dt_s;
        for (j, (st, s)) in self.substations.iter_mut().zip(&sol.substations).enumerate() {
            let x = [s.current_a.max(0.0), (-s.current_a).max(0.0), s.power_w];
            st.out_j += s.power_w.max(0.0) * dt;
            st.in_j += (-s.power_w).max(0.0) * dt;
            for (peak, v) in st.peak.iter_mut().zip(x) {
                *peak = peak.max(v);
            }
            let bin = ((x[RECT] / DURATION_BIN_A) as usize).min(DURATION_BINS - 1);
            st.duration[bin] += 1;
            self.substation_x[3 * j..3 * j + 3].copy_from_slice(&x);
        }
        self.substation_windows.push(&self.substation_x, state.time_s);
    }

    fn add_conductors(&mut self, t: f64) {
        if self.conductor_x.is_empty() {
            return;
        }
        for ((x, peak), c) in self.conductor_x.iter_mut().zip(&mut self.conductor_peak).zip(&self.spec.conductors) {
            *x = match c.kind {
                ConductorKind::Section { span, .. } => self.span_a[span],
                ConductorKind::Link { link } => self.link_a[link],
            };
            peak.offer(*x, t);
        }
        self.conductor_windows.push(&self.conductor_x, t);
    }

    /// The `evaluations` of the summary; `vehicle_ids` by run, `track_ids` by track.
    pub fn evaluations(&self, sim: &Simulation, vehicle_ids: &[String], track_ids: &[String]) -> Evaluations {
        let substation_ids = sim.electrical.as_ref().map_or(&[][..], |e| &e.substation_ids[..]);
        Evaluations {
            windows_s: self.spec.windows.iter().map(|w| w.window_s).collect(),
            trains: self.train_evaluations(vehicle_ids),
            zones: self.zone_evaluations(vehicle_ids, track_ids),
            substations: substation_ids
                .iter()
                .cloned()
                .zip((0..self.substations.len()).map(|j| self.substation(j)))
                .collect(),
            conductors: self
                .spec
                .conductors
                .iter()
                .enumerate()
                .map(|(k, c)| (c.id.clone(), self.conductor(k, track_ids)))
                .collect(),
            energy: Default::default(),
        }
    }

    /// Steps run.
    fn steps(&self) -> u64 {
        self.steps_seen
    }

    fn train_evaluations(&self, vehicle_ids: &[String]) -> BTreeMap<String, TrainEvaluation> {
        let nr = self.trains.len();
        vehicle_ids
            .iter()
            .enumerate()
            .map(|(i, id)| {
                let mut pass: Option<bool> = None;
                for (z, zone) in self.spec.zones.iter().enumerate() {
                    let (Some(min), Some(mean)) = (zone.train_min_v, self.zone_trains[z * nr + i].mean()) else {
                        continue;
                    };
                    pass = Some(pass.unwrap_or(true) && mean >= min);
                }
                let e = TrainEvaluation {
                    umean_useful_v: self.trains[i].mean(),
                    traction_s: self.trains[i].steps as f64 * self.dt_s,
                    unsupplied_traction_s: self.unsupplied[i] as f64 * self.dt_s,
                    pass,
                };
                (id.clone(), e)
            })
            .collect()
    }

    fn zone_evaluations(&self, vehicle_ids: &[String], track_ids: &[String]) -> BTreeMap<String, ZoneEvaluation> {
        let nr = self.trains.len();
        let mut out = BTreeMap::new();
        for (z, zone) in self.spec.zones.iter().enumerate() {
            let lowest = (0..nr)
                .filter_map(|i| self.zone_trains[z * nr + i].mean().map(|m| (m, i)))
                .min_by(|a, b| a.0.total_cmp(&b.0));
            let periodic = self.spec.period_steps.and_then(|_| self.zone_lowest[z].get());
            let umean = match periodic {
                Some((neg, _)) => Some(-neg),
                None => self.zones[z].mean(),
            };
            let longer = self.spec.period_steps.is_some_and(|n| self.steps() < n as u64);
            let mut pass = None;
            if let (Some(min), Some(u)) = (zone.zone_min_v, umean) {
                pass = Some(u >= min);
            }
            if let (Some(min), Some((m, _))) = (zone.train_min_v, lowest) {
                pass = Some(pass.unwrap_or(true) && m >= min);
            }
            let e = ZoneEvaluation {
                tracks: zone.tracks.iter().map(|&t| track_ids[t].clone()).collect(),
                line_category: zone.line_category,
                umean_useful_v: umean,
                umean_useful_zone_min_v: zone.zone_min_v,
                umean_useful_train_min_v: zone.train_min_v,
                lowest_train: lowest.map(|(_, i)| vehicle_ids[i].clone()),
                lowest_train_umean_useful_v: lowest.map(|(m, _)| m),
                traction_s: self.zones[z].steps as f64 * self.dt_s,
                period_s: self.spec.period_steps.map(|n| n as f64 * self.dt_s),
                period_end_s: periodic.map(|(_, t)| t),
                period_longer_than_run: longer,
                pass,
            };
            out.insert(zone.id.clone(), e);
        }
        out
    }

    /// A window's evaluation from its highest sums of values and of squares (and of
    /// power), against `allowed` (A): the mean for substations, the rms (`ratio_of_rms`,
    /// thermal) for conductors. `whole` gives the continuous window's figures over the whole
    /// run (mean, rms, mean power) when the run is shorter than it.
    #[allow(clippy::too_many_arguments)]
    fn window(
        &self,
        w: &WindowSpec,
        full: bool,
        h: [Highest; 5],
        power: bool,
        whole: Option<(f64, f64, Option<f64>)>,
        multiple: Option<f64>,
        allowed: Option<f64>,
        ratio_of_rms: bool,
    ) -> WindowEvaluation {
        let end_s = self.last_time_s;
        let n = w.steps as f64;
        let of_sum = |h: Highest| h.get().map(|(x, t)| (x / n, t));
        let of_sum_sq = |h: Highest| h.get().map(|(x, t)| ((x / n).max(0.0).sqrt(), t));
        let (status, window_s, m, r, p) = match (full, whole) {
            (true, _) => {
                let p = if power { of_sum(h[2]) } else { None };
                (WindowStatus::Evaluated, w.window_s, of_sum(h[0]), of_sum_sq(h[1]), p)
            }
            (false, Some((wm, wr, wp))) if w.continuous && self.steps() > 0 => (
                WindowStatus::WholeRun,
                self.steps() as f64 * self.dt_s,
                Some((wm, end_s)),
                Some((wr, end_s)),
                wp.map(|x| (x, end_s)),
            ),
            _ => (WindowStatus::LongerThanRun, w.window_s, None, None, None),
        };
        let compared = if ratio_of_rms { r } else { m };
        let ratio = allowed.zip(compared).map(|(a, (x, _))| x / a);
        WindowEvaluation {
            window_s,
            continuous: w.continuous,
            status,
            max_mean_current_a: m.map(|x| x.0),
            max_mean_current_at_s: m.map(|x| x.1),
            max_rms_current_a: r.map(|x| x.0),
            max_rms_current_at_s: r.map(|x| x.1),
            max_mean_power_w: p.map(|x| x.0),
            max_mean_power_at_s: p.map(|x| x.1),
            multiple,
            allowed_current_a: allowed,
            ratio,
            pass: ratio.map(|x| x <= 1.0),
        }
    }

    fn substation(&self, j: usize) -> SubstationEvaluation {
        let st = &self.substations[j];
        let rating = &self.spec.substations[j];
        let tr = &self.substation_windows;
        let n = tr.seen().max(1) as f64;
        let whole = |c: usize, power: bool| {
            let (q, p) = (3 * j + c, 3 * j + POWER);
            (tr.total[q] / n, (tr.total_sq[q] / n).max(0.0).sqrt(), power.then(|| tr.total[p] / n))
        };
        let mut windows = Vec::new();
        let mut inverter_windows = Vec::new();
        for (k, w) in self.spec.windows.iter().enumerate() {
            let full = tr.full(k);
            let h = highest(&tr.windows[k], 3 * j);
            let m = rating.multiples[k];
            let allowed = m.zip(rating.rated_current_a).map(|(m, r)| m * r);
            windows.push(self.window(w, full, h, true, Some(whole(RECT, true)), m, allowed, false));
            if rating.reversible {
                let allowed = m.zip(rating.inverter_rated_current_a).map(|(m, r)| m * r);
                let inv = [h[3], h[4], Highest::default(), Highest::default(), Highest::default()];
                inverter_windows.push(self.window(w, full, inv, false, Some(whole(INV, false)), m, allowed, false));
            }
        }
        let pass = all_pass(windows.iter().chain(&inverter_windows));
        SubstationEvaluation {
            reversible: rating.reversible,
            rated_current_a: rating.rated_current_a,
            inverter_rated_current_a: rating.inverter_rated_current_a,
            duty_class: rating.duty_class.clone(),
            peak_current_a: st.peak[RECT],
            peak_inverter_current_a: st.peak[INV],
            peak_power_w: st.peak[POWER],
            energy_out_kwh: kwh(st.out_j),
            energy_in_kwh: kwh(st.in_j),
            windows,
            inverter_windows,
            load_duration: load_duration(&st.duration, self.dt_s),
            pass,
        }
    }

    fn conductor(&self, k: usize, track_ids: &[String]) -> ConductorEvaluation {
        let tr = &self.conductor_windows;
        let c = &self.spec.conductors[k];
        let n = tr.seen().max(1) as f64;
        let whole = (tr.total[k] / n, (tr.total_sq[k] / n).max(0.0).sqrt(), None);
        let windows: Vec<WindowEvaluation> = self
            .spec
            .windows
            .iter()
            .enumerate()
            .map(|(j, w)| {
                let h = highest(&tr.windows[j], k);
                self.window(w, tr.full(j), h, false, Some(whole), None, c.rated_current_a, true)
            })
            .collect();
        let (kind, track, from_m, to_m) = match c.kind {
            ConductorKind::Section { track, from_m, to_m, .. } => {
                ("section", Some(track_ids[track].clone()), Some(from_m), Some(to_m))
            }
            ConductorKind::Link { .. } => ("link", None, None, None),
        };
        let peak = self.conductor_peak[k].get().unwrap_or((0.0, self.last_time_s));
        ConductorEvaluation {
            kind,
            track,
            from_m,
            to_m,
            rated_current_a: c.rated_current_a,
            peak_current_a: peak.0,
            peak_current_at_s: peak.1,
            pass: all_pass(windows.iter()),
            windows,
        }
    }
}

/// The highest sums of window `w` from quantity `q` on: of the values and of the squares
/// of `q`, of the values of `q + POWER`, of the values and squares of `q + INV` (the last
/// three for substations only).
fn highest(w: &WindowSums, q: usize) -> [Highest; 5] {
    let h = |v: &[f64], at: &[f64], i: usize| match v.get(i) {
        Some(&value) => Highest { value, at_s: at[i] },
        None => Highest::default(),
    };
    [
        h(&w.max_sum, &w.max_sum_at_s, q),
        h(&w.max_sum_sq, &w.max_sum_sq_at_s, q),
        h(&w.max_sum, &w.max_sum_at_s, q + POWER),
        h(&w.max_sum, &w.max_sum_at_s, q + INV),
        h(&w.max_sum_sq, &w.max_sum_sq_at_s, q + INV),
    ]
}

impl Evaluator {
    /// The element ids of the window rows: the substations', then the conductors'.
    pub fn element_ids(&self, sim: &Simulation) -> Vec<String> {
        let substations = sim.electrical.as_ref().map_or(&[][..], |e| &e.substation_ids[..]);
        substations.iter().cloned().chain(self.spec.conductors.iter().map(|c| c.id.clone())).collect()
    }

    /// The window rows of a recorded step: each full window every tenth of its length (in
    /// multiples of `record_every` steps).
    pub fn record_windows(&self, step: u64, record_every: u64, rows: &mut Staged<WindowColumns>) {
        let t = self.last_time_s;
        let ns = self.substations.len();
        for (k, spec) in self.spec.windows.iter().enumerate() {
            let every = record_every * (spec.steps as u64 / 10 / record_every).max(1);
            if step % every != 0 {
                continue;
            }
            let mut row = |element: usize, conductor: u32, mean: f64, rms: f64, power: f64| {
                rows.push(WindowRow {
                    time_s: t,
                    element_index: element as u32,
                    conductor,
                    window_s: spec.window_s,
                    mean_current_a: mean,
                    rms_current_a: rms,
                    mean_power_w: power,
                })
            };
            if self.substation_windows.full(k) {
                let w = &self.substation_windows.windows[k];
                for j in 0..ns {
                    let q = 3 * j + RECT;
                    row(j, 0, w.mean(w.sum[q]), w.rms(w.sum_sq[q]), w.mean(w.sum[3 * j + POWER]));
                }
            }
            if self.conductor_windows.full(k) {
                let w = &self.conductor_windows.windows[k];
                for c in 0..self.conductor_x.len() {
                    row(ns + c, 1, w.mean(w.sum[c]), w.rms(w.sum_sq[c]), 0.0);
                }
            }
        }
    }
}

/// Every window with a verdict passes; `None` when none has one.
fn all_pass<'a>(windows: impl Iterator<Item = &'a WindowEvaluation>) -> Option<bool> {
    windows.filter_map(|w| w.pass).fold(None, |acc, p| Some(acc.unwrap_or(true) && p))
}

/// The load duration curve from the histogram: for each level with steps in it, the time
/// at or above it, highest level first.
fn load_duration(bins: &[u32], dt_s: f64) -> Vec<LoadDurationPoint> {
    let mut out = Vec::new();
    let mut steps: u64 = 0;
    for (b, &n) in bins.iter().enumerate().rev() {
        if n == 0 {
            continue;
        }
        steps += n as u64;
        out.push(LoadDurationPoint { current_a: b as f64 * DURATION_BIN_A, time_s: steps as f64 * dt_s });
    }
    out
}

impl Observer for Evaluator {
    fn supply_network(&mut self, network: &SupplyNetwork) {
        if !self.conductor_x.is_empty() {
            network.contact_currents(&mut self.span_a, &mut self.link_a);
        }
    }

    fn end_step(&mut self, state: &StepState, solution: Option<&Solution>) {
        self.last_time_s = state.time_s;
        self.steps_seen = state.step;
        if let Some(sol) = solution {
            self.add_trains(state, sol);
            self.add_substations(state, sol);
            self.add_conductors(state.time_s);
        }
    }
}
