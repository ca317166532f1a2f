//! One vehicle running one path: the per-step kernel.
//!
//! A step of `dt` seconds has two phases, so that the electrical network can sit between:
//! [`Run::demand`] plans the step and returns the electrical power demand at the
//! pantograph; [`Run::advance`] commits it with the power the network accepted.
//!
//! Integration (dynamic driving): within a step the motion is a chain of *phases* of
//! constant acceleration. A phase ends at the first event: the step end, a profile or
//! limit boundary, reaching the allowed speed, meeting the braking curve, standstill, or
//! entering the coasting zone. Event times are solved in closed form, so the vehicle never
//! crosses a braking curve or a limit and stops exactly at its stops (the position is set to
//! the stop when standstill is reached there). Forces in a motoring or coasting phase are
//! taken at the phase's mid-time speed (midpoint rule, second order); in a cruise phase
//! (speed held at the limit, no controller, so no oscillation) the force equals the
//! resistance; in a braking phase the deceleration is the service deceleration, the
//! electric brake gives what it can and friction the rest.
//!
//! Recorded values are for the step: positions and speed at its end, forces as time means
//! over the step, powers as energy over the step divided by `dt`.

use std::sync::Arc;

use super::driving::DrivingPlan;
use super::prescribed::Prescribed;
use super::profile::PathProfile;
use crate::vehicle::{Vehicle, GRAVITY_MPS2};

/// Speeds below this are standstill (m/s).
const V_EPS: f64 = 1e-6;
/// A standstill this close to a stop (or the path end) is at it (m).
const SNAP_M: f64 = 0.05;
/// Time below which a step is used up (s).
const T_EPS: f64 = 1e-12;
/// Safety bound on phases per step (each event changes the state, so few are needed).
const MAX_PHASES: usize = 64;
/// A traction-limited step uses the energy the line accepted to within this fraction.
const FIT_REL: f64 = 1e-4;
/// Simulations of a traction-limited step, at most, to fit its energy.
const MAX_FIT_STEPS: usize = 40;

/// Where a run is in its life.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Status {
    /// Not departed yet: not on the network.
    #[default]
    Waiting,
    /// Moving (or stalled) on the path.
    Running,
    /// Standing at a stop.
    Dwelling,
    /// Reached the path end (or the end of its prescription): not on the network.
    Finished,
}

/// One vehicle's values for one step (positions at the step end, forces as time means and
/// powers as energy means over the step).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StepRecord {
    /// Time at the end of the step (s).
    pub time_s: f64,
    /// On the network during this step (departed, not finished before it).
    pub active: bool,
    /// Status at the end of the step.
    pub status: Status,
    /// Leg index on the path (`trackIndicator` in [Heckmann & Streit], docs/references.md).
    pub leg: u32,
    /// Track index in the infrastructure.
    pub track: u32,
    /// Local position on that track (m, the track's own `pos`).
    pub s_m: f64,
    /// Path position S of the head (m).
    pub path_m: f64,
    /// Speed at the end of the step (m/s).
    pub speed_mps: f64,
    /// Mean acceleration over the step (m/s^2).
    pub accel_mps2: f64,
    /// Mean tractive force (N).
    pub tractive_force_n: f64,
    /// Mean electric brake force (N).
    pub electric_brake_force_n: f64,
    /// Mean friction brake force (N).
    pub friction_brake_force_n: f64,
    /// Power through the motors: traction minus electric braking (W).
    pub mech_power_w: f64,
    /// Power dissipated by the friction brakes (W, >= 0).
    pub friction_brake_power_w: f64,
    /// Electrical power demand at the pantograph, before any network limit (W).
    pub elec_power_w: f64,
    /// Power exchanged with the line after the network's answer (W): the accepted power,
    /// except that a traction-limited dynamic vehicle draws what its reduced motion needs
    /// and a braking vehicle never draws more than its demand.
    pub line_power_w: f64,
    /// Once departed: the time of its last arrival at a stop or the path end (s; NaN before
    /// any), the instant within the step, not the step's end.
    pub last_arrival_s: f64,
    /// Once departed: the time of its last departure, from its start or a stop (s).
    pub last_departure_s: f64,
}

#[derive(Debug, Clone, Copy, Default)]
struct State {
    time_s: f64,
    s_m: f64,
    v_mps: f64,
    status: Status,
    dwell_until_s: f64,
    seg: u32,
    lim: u32,
    tgt: u32,
    stop: u32,
    piece: u32,
    leg: u32,
    on_curve: bool,
    coasting: bool,
    /// Equivalent height at `s_m` (prescribed modes).
    equiv_h_m: f64,
    last_arrival_s: f64,
    last_departure_s: f64,
}

/// Energy and impulse sums over a step.
#[derive(Debug, Clone, Copy, Default)]
struct Acc {
    imp_trac: f64,
    imp_eb: f64,
    imp_fb: f64,
    work_trac: f64,
    work_eb: f64,
    work_fb: f64,
    elec_trac_j: f64,
    elec_regen_j: f64,
    active_s: f64,
    /// Speed when the step (or the run, if it departed in it) began.
    v_start: f64,
}

#[derive(Debug, Clone, Copy)]
struct Planned {
    dt_s: f64,
    next: State,
    acc: Acc,
}

/// How the motion is given.
#[derive(Debug, Clone)]
pub enum Motion {
    /// Path position given as a function of time.
    Prescribed(Arc<Prescribed>),
    /// Driven by the traction and brake limits, line limits and stops.
    Dynamic(Arc<DrivingPlan>),
}

/// One vehicle on one path, departing at a given time. Cheap to clone; a fleet is a
/// `Vec<Run>` (see [`Fleet`]).
#[derive(Debug, Clone)]
pub struct Run {
    vehicle: Arc<Vehicle>,
    profile: Arc<PathProfile>,
    motion: Motion,
    departure_s: f64,
    state: State,
    planned: Option<Planned>,
    /// Force limits from the vehicle's energy system (infinite = none: the built-in model).
    limits: ForceLimits,
}

/// Limits on the motors' forces that an external energy system (an FMU) sets for the
/// steps to come, on top of the vehicle's own curves.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ForceLimits {
    /// Largest tractive force (N).
    pub tractive_n: f64,
    /// Largest electric brake force (N); friction brakes the rest.
    pub electric_brake_n: f64,
}

impl Default for ForceLimits {
    fn default() -> Self {
        ForceLimits { tractive_n: f64::INFINITY, electric_brake_n: f64::INFINITY }
    }
}

/// The step planned by [`Run::demand`] as means over the step, for an energy system
/// outside railwatt (an FMU) to compute the power from.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PlannedMotion {
    /// Speed at the end of the step (m/s).
    pub speed_mps: f64,
    /// Mean acceleration (m/s^2).
    pub accel_mps2: f64,
    /// Mean wheel force: traction minus electric and friction braking (N).
    pub force_demand_n: f64,
    /// Mean motor power in traction (W, >= 0).
    pub traction_mech_power_w: f64,
    /// Mean motor power in electric braking (W, >= 0).
    pub brake_mech_power_w: f64,
    /// Time on the network within the step (s).
    pub on_line_s: f64,
}

/// Time to cover `d` (> 0) from speed `v` at acceleration `a`; INFINITY if never.
#[inline]
fn time_to_distance(d: f64, v: f64, a: f64) -> f64 {
    if d <= 0.0 {
        return 0.0;
    }
    let disc = v * v + 2.0 * a * d;
    if disc < 0.0 {
        return f64::INFINITY;
    }
    let den = v + disc.sqrt();
    if den <= 0.0 {
        f64::INFINITY
    } else {
        2.0 * d / den
    }
}

/// [`time_to_distance`], or infinity where `d` lies clearly beyond what the motion covers
/// in `horizon_s` (with `a` >= 0 nothing is covered sooner: v·h + a·h²/2 short of `d` by
/// more than rounding, so that the time itself would exceed the horizon): an event beyond
/// the step needs no square root.
#[inline]
fn time_within(d: f64, v: f64, a: f64, horizon_s: f64) -> f64 {
    if a >= 0.0 && horizon_s * (v + 0.5 * a * horizon_s) < d * (1.0 - 1e-9) {
        return f64::INFINITY;
    }
    time_to_distance(d, v, a)
}

/// Time until the braking-curve slack `K - 2 b S - v^2`, now `slack` (> 0), reaches 0
/// with acceleration `a`: solves `a t^2 + 2 v t - slack / (a + b) = 0` (infinity where
/// that is clearly beyond `horizon_s`, as [`time_within`]).
#[inline]
fn time_to_curve(slack: f64, v: f64, a: f64, b: f64, horizon_s: f64) -> f64 {
    if slack <= 0.0 {
        return 0.0;
    }
    if a <= -b {
        return f64::INFINITY;
    }
    // The slack falls at 2 (a + b) per metre run: the same as covering slack / (2 (a + b)).
    time_within(slack / (2.0 * (a + b)), v, a, horizon_s)
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Event {
    StepEnd,
    Boundary,
    Limit,
    Curve,
    Zero,
    CoastZone,
    Transition,
}

/// The traction law over a motoring or coasting phase.
#[derive(Debug, Clone, Copy)]
enum Drive {
    Coast,
    /// Constant tractive force (N).
    Force(f64),
    /// Constant traction power (W).
    Power(f64),
    /// Tractive force from the vehicle's table, scaled.
    Table(f64),
}

/// The events of a constant-acceleration phase, and which comes first.
struct Phase {
    rem: f64,
    v: f64,
    to_boundary_m: f64,
    lim_v: f64,
    slack: f64,
    b: f64,
    /// Slack at which the coasting zone starts (None = no zone event).
    coast_slack: Option<f64>,
    /// Speed where the traction law changes from constant force to constant power.
    transition_v: f64,
}

impl Phase {
    fn first(&self, a: f64, braking: bool) -> (f64, Event) {
        let mut best = (self.rem, Event::StepEnd);
        let mut take = |t: f64, e: Event| {
            if t < best.0 {
                best = (t, e);
            }
        };
        // Events beyond the step are never taken (`best` starts at its end): the times of
        // those clearly beyond it are not computed.
        take(time_within(self.to_boundary_m, self.v, a, self.rem), Event::Boundary);
        if a < 0.0 {
            take(self.v / -a, Event::Zero);
        }
        if a > 0.0 && self.v < self.lim_v {
            take((self.lim_v - self.v) / a, Event::Limit);
        }
        if (self.transition_v - self.v) * a > 0.0 {
            take((self.transition_v - self.v) / a, Event::Transition);
        }
        if braking {
            if self.v > self.lim_v && a < 0.0 {
                take((self.v - self.lim_v) / -a, Event::Limit);
            }
        } else {
            take(time_to_curve(self.slack, self.v, a, self.b, self.rem), Event::Curve);
            if let Some(cs) = self.coast_slack {
                take(time_to_curve(self.slack - cs, self.v, a, self.b, self.rem), Event::CoastZone);
            }
        }
        best
    }
}

/// What a dynamic step works with: the vehicle, its path profile and driving plan, and the
/// constants every phase uses.
struct Driver<'a> {
    veh: &'a Vehicle,
    prof: &'a PathProfile,
    plan: &'a DrivingPlan,
    /// Effective mass, with the rotating masses (kg).
    m_kg: f64,
    /// Weight (N), for the gradient and curve forces.
    weight_n: f64,
    /// Service deceleration of the braking curves (m/s^2).
    b_mps2: f64,
    /// Scale on the tractive force (below 1 when the network limits the power).
    k_trac: f64,
    /// Largest tractive force (N), from an external energy system; infinite for none.
    cap_n: f64,
}

/// What holds at the head for one phase.
struct Here {
    /// Head limit (m/s).
    lim_v: f64,
    /// Braking-curve slack `K - 2 b S - v^2` (m^2/s^2): on the curve at or below `tol`.
    slack: f64,
    tol: f64,
    /// The next profile or limit boundary (m).
    next_x_m: f64,
    /// Gradient and curve force (N).
    grade_n: f64,
    tunnel: bool,
}

impl Here {
    /// A phase from path position `s_m` at speed `v`, with `rem` seconds of the step left.
    #[inline]
    fn phase(&self, rem: f64, v: f64, s_m: f64, b: f64) -> Phase {
        Phase {
            rem,
            v,
            to_boundary_m: self.next_x_m - s_m,
            lim_v: self.lim_v,
            slack: self.slack,
            b,
            coast_slack: None,
            transition_v: f64::NAN,
        }
    }
}

/// What a standstill at the end of a braking curve turns out to be.
enum Rest {
    /// At a stop: dwelling.
    Dwelling,
    /// At the path end: off the network.
    Finished,
    /// Neither: free to start again.
    Free,
}

/// A phase as chosen: its constant acceleration, duration and ending event, the force
/// needed (`m a + R`) and the speed the forces are taken at.
struct Chosen {
    a_mps2: f64,
    tau_s: f64,
    event: Event,
    force_n: f64,
    v_force_mps: f64,
}

impl Run {
    /// A run with prescribed motion on `profile`, departing at `departure_s`.
    pub fn prescribed(
        vehicle: Arc<Vehicle>,
        profile: Arc<PathProfile>,
        motion: Arc<Prescribed>,
        departure_s: f64,
    ) -> Run {
        Run {
            vehicle,
            profile,
            motion: Motion::Prescribed(motion),
            departure_s,
            state: State::default(),
            planned: None,
            limits: ForceLimits::default(),
        }
    }

    /// A dynamically driven run following `plan`, departing at `departure_s`.
    pub fn dynamic(plan: Arc<DrivingPlan>, departure_s: f64) -> Run {
        Run {
            vehicle: plan.vehicle.clone(),
            profile: plan.profile.clone(),
            motion: Motion::Dynamic(plan),
            departure_s,
            state: State::default(),
            planned: None,
            limits: ForceLimits::default(),
        }
    }

    /// Sets the clock (s) before the first step (default 0).
    pub fn set_time(&mut self, time_s: f64) {
        self.state.time_s = time_s;
        self.planned = None;
    }

    /// The run's clock: the end of the last step (s).
    pub fn time_s(&self) -> f64 {
        self.state.time_s
    }

    /// Departure time (s).
    pub fn departure_s(&self) -> f64 {
        self.departure_s
    }

    /// Where the run is in its life.
    pub fn status(&self) -> Status {
        self.state.status
    }

    /// Departed and not finished.
    pub fn is_active(&self) -> bool {
        matches!(self.state.status, Status::Running | Status::Dwelling)
    }

    /// Reached its end: no longer on the network.
    pub fn is_finished(&self) -> bool {
        self.state.status == Status::Finished
    }

    /// Path position of the head (m).
    pub fn path_m(&self) -> f64 {
        self.state.s_m
    }

    /// Path position (m) at the end of the step planned by [`Run::demand`] (the current
    /// position when nothing is planned): where the vehicle is when the step's values are
    /// recorded, so where the network sees it.
    pub fn planned_path_m(&self) -> f64 {
        self.planned.as_ref().map_or(self.state.s_m, |p| p.next.s_m)
    }

    /// Speed (m/s).
    pub fn speed_mps(&self) -> f64 {
        self.state.v_mps
    }

    /// Time of the last arrival at a stop or at the path end (s; NaN before any).
    pub fn last_arrival_s(&self) -> f64 {
        self.state.last_arrival_s
    }

    /// Time of the last departure, from the start or a stop (s; NaN before it departs).
    pub fn last_departure_s(&self) -> f64 {
        self.state.last_departure_s
    }

    /// Follows `plan` from now on, a dynamic run changing its driving where the new plan
    /// differs only ahead of the next stop it comes to (another cruising speed or coasting
    /// there): the cursors into the plan are found again at the head, the rest of the state
    /// is kept. A prescribed run is not changed.
    pub fn replan(&mut self, plan: Arc<DrivingPlan>) {
        let Motion::Dynamic(_) = self.motion else { return };
        let st = &mut self.state;
        let s = st.s_m;
        let nlim = plan.limit_mps.len();
        st.lim = (plan.limit_start_m.partition_point(|&x| x <= s).max(1) - 1).min(nlim - 1) as u32;
        st.tgt = plan.target_m.partition_point(|&x| x <= s) as u32;
        self.motion = Motion::Dynamic(plan);
        self.planned = None;
    }

    /// The vehicle.
    pub fn vehicle(&self) -> &Vehicle {
        &self.vehicle
    }

    /// The path profile.
    pub fn profile(&self) -> &PathProfile {
        &self.profile
    }

    /// Plans the next step of `dt_s` seconds and returns the electrical power demand at
    /// the pantograph (W, positive drawn from the line; 0 when not on the network).
    pub fn demand(&mut self, dt_s: f64) -> f64 {
        let (next, acc) = self.simulate(dt_s, 1.0);
        self.planned = Some(Planned { dt_s, next, acc });
        self.power_of(&acc, dt_s)
    }

    /// The step planned by the last [`Run::demand`] of `dt_s` (planned now if there was
    /// none).
    pub fn planned_motion(&mut self, dt_s: f64) -> PlannedMotion {
        if !matches!(self.planned, Some(p) if p.dt_s == dt_s) {
            self.demand(dt_s);
        }
        let Some(Planned { next, acc, .. }) = self.planned else { unreachable!("planned just above") };
        let inv = 1.0 / dt_s;
        PlannedMotion {
            speed_mps: next.v_mps,
            accel_mps2: if acc.active_s > 0.0 { (next.v_mps - acc.v_start) * inv } else { 0.0 },
            force_demand_n: (acc.imp_trac - acc.imp_eb - acc.imp_fb) * inv,
            traction_mech_power_w: acc.work_trac * inv,
            brake_mech_power_w: acc.work_eb * inv,
            on_line_s: acc.active_s,
        }
    }

    /// Sets the force limits for the steps to come.
    pub fn set_force_limits(&mut self, limits: ForceLimits) {
        self.limits = limits;
    }

    /// Commits the planned step unchanged, the energy system outside railwatt having asked
    /// `elec_power_w` and exchanged `line_power_w` with the line: the motion is as planned
    /// (what the line cut reaches the energy system in the next step, and its force limits
    /// apply from then on).
    pub fn advance_as_planned(&mut self, dt_s: f64, elec_power_w: f64, line_power_w: f64) -> StepRecord {
        let planned = match self.planned.take() {
            Some(p) if p.dt_s == dt_s => p,
            _ => {
                let (next, acc) = self.simulate(dt_s, 1.0);
                Planned { dt_s, next, acc }
            }
        };
        self.state = planned.next;
        let mut rec = self.record(&planned.acc, dt_s, planned.acc.v_start);
        let on = planned.acc.active_s > 0.0;
        rec.elec_power_w = if on { elec_power_w } else { 0.0 };
        rec.line_power_w = if on { line_power_w } else { 0.0 };
        rec
    }

    /// Commits the planned step with its traction cut to `fraction` (0..1) of the planned
    /// traction energy, as [`Run::advance`] cuts it, for an energy system outside railwatt
    /// whose traction power the line cut to that fraction; records `elec_power_w` asked and
    /// `line_power_w` exchanged.
    pub fn advance_traction_cut(
        &mut self,
        dt_s: f64,
        fraction: f64,
        elec_power_w: f64,
        line_power_w: f64,
    ) -> StepRecord {
        if !matches!(self.planned, Some(p) if p.dt_s == dt_s) {
            self.demand(dt_s);
        }
        let Some(Planned { acc, .. }) = self.planned else { unreachable!("planned just above") };
        let target_w = self.power_of(&acc, dt_s) - (1.0 - fraction.clamp(0.0, 1.0)) * acc.elec_trac_j / dt_s;
        let mut rec = self.advance(dt_s, target_w);
        let on = rec.active;
        rec.elec_power_w = if on { elec_power_w } else { 0.0 };
        rec.line_power_w = if on { line_power_w } else { 0.0 };
        rec
    }

    /// Commits the step planned by [`Run::demand`] (planning it if needed) given the power
    /// the network accepted (W).
    ///
    /// Traction limited (`accepted < demand`), dynamic driving: the tractive force of every
    /// phase of the step is scaled by `k = accepted traction energy / planned traction
    /// energy` (aux and regeneration kept) and the step is planned again; braking curves are
    /// kept, so limits and stops still hold. Regeneration limited (`accepted > demand` when
    /// braking): the motion is unchanged, the surplus goes to the braking resistor.
    /// Prescribed motion never changes; only the power exchanged does.
    pub fn advance(&mut self, dt_s: f64, accepted_elec_power_w: f64) -> StepRecord {
        let planned = match self.planned.take() {
            Some(p) if p.dt_s == dt_s => p,
            _ => {
                let (next, acc) = self.simulate(dt_s, 1.0);
                Planned { dt_s, next, acc }
            }
        };
        let demand = self.power_of(&planned.acc, dt_s);
        let v0 = planned.acc.v_start;
        let mut next = planned.next;
        let mut acc = planned.acc;
        let limited = accepted_elec_power_w < demand - 1e-9 * demand.abs().max(1.0);
        let line_power_w = if limited && acc.elec_trac_j > 0.0 && matches!(self.motion, Motion::Dynamic(_)) {
            (next, acc) = self.fit_traction(dt_s, accepted_elec_power_w * dt_s, acc);
            self.power_of(&acc, dt_s)
        } else if limited {
            accepted_elec_power_w
        } else {
            accepted_elec_power_w.min(demand.max(0.0))
        };
        self.state = next;
        let mut rec = self.record(&acc, dt_s, v0);
        rec.elec_power_w = demand;
        rec.line_power_w = if acc.active_s > 0.0 { line_power_w } else { 0.0 };
        rec
    }

    /// The step with its tractive force scaled by the largest `k` in [0, 1] whose energy
    /// fits `target_j`, to within `FIT_REL` below it. The energy grows with `k` but not in
    /// proportion (from rest, a force just above the resistance moves the vehicle with
    /// little power, a smaller one not at all), so a bracket is kept (below it fits, above
    /// it exceeds): a proportional guess inside it, then its half, in turn, so that it
    /// halves at least every other step. `planned` is the step at `k` = 1, which exceeds
    /// the target.
    fn fit_traction(&self, dt_s: f64, target_j: f64, planned: Acc) -> (State, Acc) {
        let fits = |acc: &Acc| self.power_of(acc, dt_s) * dt_s <= target_j + 1e-9 * target_j.abs().max(1.0);
        let (mut k_lo, mut k_hi) = (0.0, 1.0);
        let mut best = None;
        let mut guess = (1.0, planned);
        for attempt in 0..MAX_FIT_STEPS {
            let (k, acc) = guess;
            let room = target_j - self.vehicle.aux_power_w * acc.active_s - acc.elec_regen_j;
            let proportional = if acc.elec_trac_j > 0.0 { k * room / acc.elec_trac_j } else { f64::NAN };
            let inside = proportional > k_lo && proportional < k_hi;
            let k_next = if inside && attempt % 2 == 0 { proportional } else { 0.5 * (k_lo + k_hi) };
            let (n, a) = self.simulate(dt_s, k_next);
            if fits(&a) {
                (k_lo, best) = (k_next, Some((n, a)));
                if self.power_of(&a, dt_s) * dt_s >= (1.0 - FIT_REL) * target_j {
                    break;
                }
            } else {
                k_hi = k_next;
            }
            guess = (k_next, a);
        }
        // Nothing above k = 0 fitted: no traction at all, which always fits.
        best.unwrap_or_else(|| self.simulate(dt_s, 0.0))
    }

    /// One step with the full demand accepted (no network limit).
    pub fn step(&mut self, dt_s: f64) -> StepRecord {
        let p = self.demand(dt_s);
        self.advance(dt_s, p)
    }

    fn power_of(&self, acc: &Acc, dt_s: f64) -> f64 {
        (acc.elec_trac_j + acc.elec_regen_j + self.vehicle.aux_power_w * acc.active_s) / dt_s
    }

    fn record(&mut self, acc: &Acc, dt_s: f64, v0: f64) -> StepRecord {
        let st = &mut self.state;
        let prof = &self.profile;
        let nlegs = prof.leg_track.len();
        while (st.leg as usize) + 1 < nlegs && prof.leg_start_m[st.leg as usize + 1] <= st.s_m {
            st.leg += 1;
        }
        let leg = st.leg as usize;
        let inv = 1.0 / dt_s;
        StepRecord {
            time_s: st.time_s,
            active: acc.active_s > 0.0,
            status: st.status,
            leg: st.leg,
            track: prof.leg_track[leg],
            s_m: prof.local_in(leg, st.s_m),
            path_m: st.s_m,
            speed_mps: st.v_mps,
            accel_mps2: if acc.active_s > 0.0 { (st.v_mps - v0) * inv } else { 0.0 },
            tractive_force_n: acc.imp_trac * inv,
            electric_brake_force_n: acc.imp_eb * inv,
            friction_brake_force_n: acc.imp_fb * inv,
            mech_power_w: (acc.work_trac - acc.work_eb) * inv,
            friction_brake_power_w: acc.work_fb * inv,
            elec_power_w: 0.0,
            line_power_w: 0.0,
            last_arrival_s: st.last_arrival_s,
            last_departure_s: st.last_departure_s,
        }
    }

    /// Simulates one step from the current state with tractive force scaled by `k_trac`,
    /// without committing it.
    fn simulate(&self, dt_s: f64, k_trac: f64) -> (State, Acc) {
        let mut st = self.state;
        let mut acc = Acc::default();
        let t0 = st.time_s;
        let t1 = t0 + dt_s;
        st.time_s = t1;
        let offset = match st.status {
            Status::Finished => return (st, acc),
            Status::Waiting => {
                if self.departure_s >= t1 {
                    return (st, acc);
                }
                self.depart(&mut st);
                (self.departure_s - t0).max(0.0)
            }
            _ => 0.0,
        };
        let start = t0 + offset;
        acc.v_start = st.v_mps;
        let end = match &self.motion {
            Motion::Dynamic(plan) => self.dynamic_step(plan, &mut st, start, dt_s - offset, k_trac, &mut acc),
            Motion::Prescribed(p) => self.prescribed_step(p, &mut st, start, dt_s - offset, &mut acc),
        };
        acc.active_s = end - start;
        (st, acc)
    }

    fn depart(&self, st: &mut State) {
        st.status = Status::Running;
        st.last_arrival_s = f64::NAN;
        st.last_departure_s = self.departure_s;
        match &self.motion {
            Motion::Dynamic(_) => {
                st.s_m = 0.0;
                st.v_mps = 0.0;
            }
            Motion::Prescribed(p) => {
                st.s_m = p.s_m[0];
                st.v_mps = p.v_mps[0];
                let i = self.profile.segment_at(st.s_m);
                st.seg = i as u32;
                st.equiv_h_m = self.profile.equiv_height_in(i, st.s_m);
                st.leg = self.profile.leg_at(st.s_m) as u32;
            }
        }
    }

    /// Dynamic driving over `[now, now + rem]`; returns the time the vehicle left the
    /// network (finished) or the step end.
    fn dynamic_step(
        &self,
        plan: &DrivingPlan,
        st: &mut State,
        mut now: f64,
        mut rem: f64,
        k_trac: f64,
        acc: &mut Acc,
    ) -> f64 {
        let d = Driver::new(&self.vehicle, &self.profile, plan, k_trac, self.limits.tractive_n);
        for _ in 0..MAX_PHASES {
            if rem <= T_EPS {
                break;
            }
            match st.status {
                Status::Finished => return now,
                Status::Waiting => break,
                Status::Dwelling => {
                    // The dwell, and no earlier than the stop's scheduled departure.
                    let until = st.dwell_until_s.max(self.departure_s + plan.stops[st.stop as usize].depart_after_s);
                    let left = (until - now).max(0.0);
                    if left >= rem {
                        break;
                    }
                    now += left;
                    rem -= left;
                    leave_stop(st, now);
                    continue;
                }
                Status::Running => {}
            }
            d.catch_up(st);
            let here = d.here(st);
            let resist = |v: f64| d.veh.davis_resistance_n(v, here.tunnel) + here.grade_n;
            let mut v = st.v_mps;
            // On the braking curve, at or past it, or above the limit: brake.
            let mut braking = st.on_curve || here.slack <= here.tol || v > here.lim_v + V_EPS;
            if braking && v <= V_EPS {
                match d.at_rest(st, now) {
                    Rest::Dwelling => continue,
                    Rest::Finished => return now,
                    Rest::Free => (braking, v) = (false, 0.0),
                }
            }
            let mut ph = here.phase(rem, v, st.s_m, d.b_mps2);
            let chosen = if braking {
                st.coasting = false;
                d.braking(&ph, &resist)
            } else if let Some(c) = d.off_curve(st, &mut ph, &resist) {
                c
            } else {
                // Stalled: the vehicle cannot start here; it stands out the step.
                st.v_mps = 0.0;
                now += rem;
                rem = 0.0;
                break;
            };
            let ds = d.run_phase(st, &ph, &chosen, here.next_x_m);
            self.account(acc, chosen.force_n, chosen.v_force_mps, chosen.tau_s, ds);
            now += chosen.tau_s;
            rem -= chosen.tau_s;
        }
        now + rem.max(0.0)
    }

    /// Splits the force needed into traction, electric and friction braking and adds the
    /// phase's impulses and energies.
    #[inline]
    fn account(&self, acc: &mut Acc, f_need: f64, v: f64, tau: f64, ds: f64) {
        let veh = &*self.vehicle;
        if f_need >= 0.0 {
            acc.imp_trac += f_need * tau;
            acc.work_trac += f_need * ds;
            acc.elec_trac_j += f_need * ds / veh.traction_efficiency.at(v);
        } else {
            let brake = -f_need;
            let eb = brake.min(veh.max_electric_brake_force_n(v)).min(self.limits.electric_brake_n);
            let fb = brake - eb;
            acc.imp_eb += eb * tau;
            acc.work_eb += eb * ds;
            acc.elec_regen_j -= eb * ds * veh.regen_efficiency.at(v);
            acc.imp_fb += fb * tau;
            acc.work_fb += fb * ds;
        }
    }

    /// Prescribed motion over `[now, now + rem]`; returns the time the vehicle left the
    /// network (finished) or the step end.
    fn prescribed_step(&self, p: &Prescribed, st: &mut State, now: f64, mut rem: f64, acc: &mut Acc) -> f64 {
        let npieces = p.pieces();
        let step_end = now + rem;
        let mut t = now - self.departure_s; // time after departure
        let mut left_at = f64::NAN;
        for _ in 0..MAX_PHASES {
            if rem <= T_EPS {
                break;
            }
            let i = st.piece as usize;
            let t_end = p.t_s[i + 1];
            if t >= t_end - T_EPS {
                if i + 1 < npieces {
                    st.piece += 1;
                    continue;
                }
                st.status = Status::Finished;
                left_at = self.departure_s + t;
                break;
            }
            let (tau, s1, v1, mut finished) = self.piece_until_end(p, i, t, rem.min(t_end - t));
            self.follow(st, s1, v1, tau, acc);
            t += tau;
            rem -= tau;
            if i + 1 == npieces && t >= t_end - T_EPS {
                finished = true;
            }
            if finished {
                st.status = Status::Finished;
                st.last_arrival_s = self.departure_s + t;
                left_at = self.departure_s + t;
                break;
            }
        }
        if left_at.is_nan() {
            step_end
        } else {
            left_at
        }
    }

    /// Piece `i` of the prescription from `t` (s after departure) for `tau_s`, cut where
    /// it reaches the path end: (duration in s, end position in m, end speed in m/s,
    /// reached the path end).
    fn piece_until_end(&self, p: &Prescribed, i: usize, t: f64, tau_s: f64) -> (f64, f64, f64, bool) {
        let length_m = self.profile.length_m;
        let (s1, v1) = p.state_in(i, t + tau_s);
        if s1 >= length_m {
            let (sn, vn) = p.state_in(i, t);
            let tau_s = time_to_distance(length_m - sn, vn, p.a_mps2[i]).min(tau_s);
            (tau_s, length_m, (vn + p.a_mps2[i] * tau_s).max(0.0), true)
        } else {
            (tau_s, s1, v1, false)
        }
    }

    /// Moves a prescribed run to `s1_m` at `v1_mps` over `tau_s` and accounts the force that
    /// motion needs, from the work: kinetic energy, resistance and equivalent height.
    fn follow(&self, st: &mut State, s1_m: f64, v1_mps: f64, tau_s: f64, acc: &mut Acc) {
        let veh = &*self.vehicle;
        let prof = &*self.profile;
        let nseg = prof.grade_permille.len();
        let tunnel = prof.tunnel[st.seg as usize];
        while (st.seg as usize) + 1 < nseg && prof.seg_start_m[st.seg as usize + 1] <= s1_m {
            st.seg += 1;
        }
        let h1 = prof.equiv_height_in(st.seg as usize, s1_m);
        let ds = s1_m - st.s_m;
        if ds > 0.0 {
            let vm = ds / tau_s;
            let work = 0.5 * veh.effective_mass_kg() * (v1_mps * v1_mps - st.v_mps * st.v_mps)
                + veh.davis_resistance_n(vm, tunnel) * ds
                + veh.mass_kg * GRAVITY_MPS2 * (h1 - st.equiv_h_m);
            self.account(acc, work / ds, vm, tau_s, ds);
        }
        st.s_m = s1_m;
        st.v_mps = v1_mps;
        st.equiv_h_m = h1;
    }
}

/// Ends a dwell at `now`: the run leaves the stop, with no braking curve or coasting kept
/// from it.
#[inline]
fn leave_stop(st: &mut State, now: f64) {
    st.status = Status::Running;
    st.last_departure_s = now;
    st.stop += 1;
    st.on_curve = false;
    st.coasting = false;
}

impl<'a> Driver<'a> {
    #[inline]
    fn new(veh: &'a Vehicle, prof: &'a PathProfile, plan: &'a DrivingPlan, k_trac: f64, cap_n: f64) -> Driver<'a> {
        Driver {
            veh,
            prof,
            plan,
            m_kg: veh.effective_mass_kg(),
            weight_n: veh.mass_kg * GRAVITY_MPS2,
            b_mps2: plan.brake_decel_mps2,
            k_trac,
            cap_n,
        }
    }

    /// Moves the segment, limit and target cursors up to the head. Passing a target drops
    /// the braking curve and coasting, which were for that target.
    #[inline]
    fn catch_up(&self, st: &mut State) {
        let (prof, plan, s) = (self.prof, self.plan, st.s_m);
        let nseg = prof.grade_permille.len();
        let nlim = plan.limit_mps.len();
        while (st.seg as usize) + 1 < nseg && prof.seg_start_m[st.seg as usize + 1] <= s {
            st.seg += 1;
        }
        while (st.lim as usize) + 1 < nlim && plan.limit_start_m[st.lim as usize + 1] <= s {
            st.lim += 1;
        }
        let tgt_before = st.tgt;
        while plan.target_m[st.tgt as usize] <= s {
            st.tgt += 1;
        }
        if st.tgt != tgt_before {
            st.on_curve = false;
            st.coasting = false;
        }
    }

    /// What holds at the head for the next phase (the cursors caught up).
    #[inline]
    fn here(&self, st: &State) -> Here {
        let (prof, plan, b) = (self.prof, self.plan, self.b_mps2);
        let (s, v) = (st.s_m, st.v_mps);
        let (seg, lim, stop) = (st.seg as usize, st.lim as usize, st.stop as usize);
        let nseg = prof.grade_permille.len();
        let nlim = plan.limit_mps.len();
        let k_stop = if stop < plan.stops.len() { 2.0 * b * plan.stops[stop].position_m } else { f64::INFINITY };
        let kk = plan.target_kmin[st.tgt as usize].min(k_stop);
        let next_x = {
            let a = if seg + 1 < nseg { prof.seg_start_m[seg + 1] } else { f64::INFINITY };
            let c = if lim + 1 < nlim { plan.limit_start_m[lim + 1] } else { f64::INFINITY };
            a.min(c)
        };
        Here {
            lim_v: plan.limit_mps[lim],
            slack: kk - 2.0 * b * s - v * v,
            tol: 1e-9 * kk.abs().max(1.0),
            next_x_m: next_x,
            grade_n: self.weight_n * (prof.grade_permille[seg] + prof.curve_permille[seg]) * 1e-3,
            tunnel: prof.tunnel[seg],
        }
    }

    /// At rest where the braking curve ends: a stop (dwell), the path end (finish), or
    /// neither (free to start again, off the curve).
    #[inline]
    fn at_rest(&self, st: &mut State, now: f64) -> Rest {
        let (plan, s, stop) = (self.plan, st.s_m, st.stop as usize);
        st.v_mps = 0.0;
        if stop < plan.stops.len() && (plan.stops[stop].position_m - s).abs() <= SNAP_M {
            st.s_m = plan.stops[stop].position_m;
            st.status = Status::Dwelling;
            st.dwell_until_s = now + plan.stops[stop].dwell_s;
            st.last_arrival_s = now;
            st.on_curve = false;
            st.coasting = false;
            return Rest::Dwelling;
        }
        if self.prof.length_m - s <= SNAP_M {
            st.s_m = self.prof.length_m;
            st.status = Status::Finished;
            st.last_arrival_s = now;
            return Rest::Finished;
        }
        st.on_curve = false;
        Rest::Free
    }

    /// A phase on the braking curve: the service deceleration, with the electric brake
    /// and friction sharing the force; faster where traction cannot hold it uphill.
    #[inline]
    fn braking(&self, ph: &Phase, resist: &impl Fn(f64) -> f64) -> Chosen {
        let (m, b, v) = (self.m_kg, self.b_mps2, ph.v);
        let (t0, _) = ph.first(-b, true);
        let vmid = (v - 0.5 * b * t0).max(0.0);
        let need = -m * b + resist(vmid);
        let cap = self.tractive_effort_n(vmid);
        if need > cap {
            // Not enough traction to follow the curve uphill: decelerate faster.
            let a1 = (cap - resist(vmid)) / m;
            let (t1, e1) = ph.first(a1, true);
            Chosen { a_mps2: a1, tau_s: t1, event: e1, force_n: cap, v_force_mps: vmid }
        } else {
            let (t1, e1) = ph.first(-b, true);
            Chosen { a_mps2: -b, tau_s: t1, event: e1, force_n: need, v_force_mps: vmid }
        }
    }

    /// A phase off the braking curve: cruising at the limit where the vehicle can hold
    /// it, else motoring or coasting; None when stalled (it cannot start here).
    #[inline]
    fn off_curve(&self, st: &mut State, ph: &mut Phase, resist: &impl Fn(f64) -> f64) -> Option<Chosen> {
        if ph.v <= V_EPS {
            // Coasting to a standstill short of the target: the driver starts again.
            st.coasting = false;
        }
        self.watch_coast_zone(st, ph);
        if let Some(c) = self.cruise(st.coasting, ph, resist) {
            return Some(c);
        }
        let drive = self.drive_law(st.coasting, ph.v, resist);
        if let Drive::Force(f) = drive {
            if ph.v <= V_EPS && f <= resist(0.0) {
                return None;
            }
        }
        if let Some(tv) = self.transition_speed() {
            ph.transition_v = tv;
        }
        Some(self.motoring(drive, ph, resist))
    }

    /// Starts coasting inside the coasting zone, or makes reaching the zone end the phase.
    #[inline]
    fn watch_coast_zone(&self, st: &mut State, ph: &mut Phase) {
        let Some(c) = self.plan.coasting else { return };
        let d_m = self.plan.coast_by_section_m.get(st.stop as usize).copied().unwrap_or(c.max_distance_m);
        let cs = 2.0 * self.b_mps2 * d_m;
        if !st.coasting && ph.v >= c.min_speed_fraction * ph.lim_v {
            if ph.slack <= cs {
                st.coasting = true;
            } else {
                ph.coast_slack = Some(cs);
            }
        }
    }

    /// Holding the limit speed, the force equal to the resistance: if gravity holds it, or
    /// traction can and the driver is not coasting.
    #[inline]
    fn cruise(&self, coasting: bool, ph: &mut Phase, resist: &impl Fn(f64) -> f64) -> Option<Chosen> {
        let lim_v = ph.lim_v;
        let at_limit = ph.v >= lim_v - V_EPS;
        if !at_limit {
            return None;
        }
        let hold_force = resist(lim_v);
        if hold_force <= 0.0 || (!coasting && hold_force <= self.tractive_effort_n(lim_v)) {
            ph.v = lim_v;
            let (t1, e1) = ph.first(0.0, false);
            Some(Chosen { a_mps2: 0.0, tau_s: t1, event: e1, force_n: hold_force, v_force_mps: lim_v })
        } else {
            None
        }
    }

    /// Moves the head through the phase and onto the event that ends it exactly (boundary,
    /// limit speed, standstill...); returns the distance run (m).
    #[inline]
    fn run_phase(&self, st: &mut State, ph: &Phase, c: &Chosen, next_x_m: f64) -> f64 {
        let (s, v, a, tau) = (st.s_m, ph.v, c.a_mps2, c.tau_s);
        let ds = (tau * (v + 0.5 * a * tau)).max(0.0);
        let mut s1 = (s + ds).min(next_x_m).min(self.prof.length_m);
        let mut v1 = (v + a * tau).max(0.0);
        match c.event {
            Event::Boundary => s1 = next_x_m,
            Event::Limit => v1 = ph.lim_v,
            Event::Curve => st.on_curve = true,
            Event::Zero => v1 = 0.0,
            Event::CoastZone => st.coasting = true,
            Event::Transition => v1 = ph.transition_v,
            Event::StepEnd => {}
        }
        st.s_m = s1;
        st.v_mps = v1;
        s1 - s
    }

    /// The tractive effort available at `v` (N): the curve, scaled, within the cap.
    #[inline]
    fn tractive_effort_n(&self, v: f64) -> f64 {
        (self.k_trac * self.veh.max_tractive_force_n(v)).min(self.cap_n)
    }

    /// A force-power curve's starting force and power as scaled and capped, and the speed
    /// where it turns from force to power.
    #[inline]
    fn force_power(&self, start_force_n: f64, power_w: f64) -> (f64, f64, f64) {
        let (f, p) = (self.k_trac * start_force_n, self.k_trac * power_w);
        if f <= self.cap_n {
            (f, p, power_w / start_force_n)
        } else {
            (self.cap_n, p, p / self.cap_n)
        }
    }

    /// The speed where a force-power traction curve turns from force to power.
    fn transition_speed(&self) -> Option<f64> {
        match self.veh.traction {
            crate::vehicle::Traction::ForcePower { start_force_n, power_w } => {
                Some(self.force_power(start_force_n, power_w).2)
            }
            crate::vehicle::Traction::Table(_) => None,
        }
    }

    /// The traction law for a phase starting at speed `v`.
    fn drive_law(&self, coasting: bool, v: f64, resist: &impl Fn(f64) -> f64) -> Drive {
        if coasting {
            return Drive::Coast;
        }
        let k = self.k_trac;
        match self.veh.traction {
            crate::vehicle::Traction::ForcePower { start_force_n, power_w } => {
                let (f, p, vc) = self.force_power(start_force_n, power_w);
                // At the transition speed itself, go on the side the vehicle is heading for.
                let below =
                    v < vc * (1.0 - 1e-12) || (v <= vc * (1.0 + 1e-12) && start_force_n.min(self.cap_n) <= resist(vc));
                if below {
                    Drive::Force(f)
                } else {
                    Drive::Power(p)
                }
            }
            crate::vehicle::Traction::Table(_) => Drive::Table(k),
        }
    }

    /// A motoring or coasting phase: its constant acceleration, duration, ending event,
    /// mean tractive force and mid-time speed. The acceleration is found by fixed-point
    /// iteration on the midpoint rule; under constant power the end speed comes from the
    /// energy balance `m/2 (v1^2 - v^2) = P tau - R (v + v1)/2 tau`, which stays exact from
    /// standstill.
    fn motoring(&self, drive: Drive, ph: &Phase, resist: &impl Fn(f64) -> f64) -> Chosen {
        let m = self.m_kg;
        let v = ph.v;
        let force = |u: f64| match drive {
            Drive::Coast => 0.0,
            Drive::Force(f) => f,
            Drive::Power(p) => p / u.max(1e-9),
            Drive::Table(k) => (k * self.veh.max_tractive_force_n(u)).min(self.cap_n),
        };
        let power_accel = |p: f64, tau: f64, r: f64| {
            let beta = 0.5 * r * tau;
            let gamma = 0.5 * m * v * v + p * tau - beta * v;
            let v1 = if gamma <= 0.0 { 0.0 } else { (-beta + (beta * beta + 2.0 * m * gamma).sqrt()) / m };
            (v1 - v) / tau
        };
        let mut a = match drive {
            Drive::Power(p) => power_accel(p, ph.rem, resist(v)),
            _ => (force(v) - resist(v)) / m,
        };
        let mut tau = ph.rem;
        let mut ev = Event::StepEnd;
        for _ in 0..3 {
            (tau, ev) = ph.first(a, false);
            if tau <= 1e-15 {
                break;
            }
            let vm = (v + 0.5 * a * tau).max(0.0);
            a = match drive {
                Drive::Power(p) => power_accel(p, tau, resist(vm)),
                _ => (force(vm) - resist(vm)) / m,
            };
        }
        let (t_final, e_final) = ph.first(a, false);
        if t_final < tau {
            (tau, ev) = (t_final, e_final);
        }
        let vm = (v + 0.5 * a * tau).max(0.0);
        let f = if let Drive::Coast = drive { 0.0 } else { m * a + resist(vm) };
        Chosen { a_mps2: a, tau_s: tau, event: ev, force_n: f, v_force_mps: vm }
    }
}

/// A fleet: runs stepped together, with the network (if any) between the two phases.
#[derive(Debug, Clone, Default)]
pub struct Fleet {
    /// The runs, in a fixed order (the index is the vehicle's number).
    pub runs: Vec<Run>,
}

impl Fleet {
    /// Plans the step for every run; `demand_w[i]` gets run i's demand (W).
    pub fn demand(&mut self, dt_s: f64, demand_w: &mut [f64]) {
        for (run, d) in self.runs.iter_mut().zip(demand_w.iter_mut()) {
            *d = run.demand(dt_s);
        }
    }

    /// Commits the step for every run with the accepted powers; fills `records`.
    pub fn advance(&mut self, dt_s: f64, accepted_w: &[f64], records: &mut [StepRecord]) {
        for ((run, &p), r) in self.runs.iter_mut().zip(accepted_w).zip(records.iter_mut()) {
            *r = run.advance(dt_s, p);
        }
    }

    /// Every run has finished.
    pub fn all_finished(&self) -> bool {
        self.runs.iter().all(Run::is_finished)
    }
}

#[cfg(test)]
mod tests {
    use super::{time_to_distance, time_within};

    #[test]
    fn an_event_within_the_horizon_keeps_its_time_and_none_beyond_it_is_taken_sooner() {
        // Distances, speeds and accelerations around where the shortcut decides: every
        // time within the horizon is time_to_distance's own, every other one beyond it.
        let mut seed = 11u64;
        let mut next = || crate::test_random::uniform(&mut seed);
        let mut skipped = 0;
        for k in 0..100_000 {
            let (v, a, h) = (30.0 * next(), 2.0 * next() - 0.5, 2.0 * next());
            let reach = h * (v + 0.5 * a * h);
            // Near the reach of the horizon, on either side, and anywhere.
            let d = [reach * (1.0 + 1e-9 * (next() - 0.5)), reach * (0.5 + next()), 100.0 * next()][k % 3];
            let (exact, fast) = (time_to_distance(d, v, a), time_within(d, v, a, h));
            if exact <= h {
                assert_eq!(fast.to_bits(), exact.to_bits(), "d {d} v {v} a {a} h {h}");
            } else {
                assert!(fast > h, "d {d} v {v} a {a} h {h}: {fast} against {exact}");
            }
            skipped += (fast != exact) as u32;
        }
        assert!(skipped > 10_000, "the shortcut is taken ({skipped} times)");
    }
}
