//! The per-step load flow on a [`Network`]: loads placed into its spans, Newton with an
//! active set, span chains eliminated with 2×2 blocks, the condensed fixed system factored
//! by LDLᵀ on the network's symbolic pattern. See the [module docs](super) for the model.
//!
//! The pieces, in the order a solve runs them:
//! - [`placement`]: which node each load is at, the groups of loads per node, first guesses;
//! - [`newton`]: element currents ([`laws`]), the mismatch, Newton's loop and line search,
//!   with the active-set updates of [`active_set`];
//! - [`assembly`]: one Newton step (chain elimination, LDLᵀ, bordered constraints);
//! - [`results`]: the [`Solution`], and the memo of each load for the next step;
//! - here: the continuation on the load scale when Newton alone fails, and the diagnosis
//!   of a state with no solution.

mod active_set;
mod assembly;
mod descent;
mod earth;
mod laws;
mod newton;
mod one_side;
mod placement;
mod results;
mod workspace;

use self::laws::Limit;
use self::workspace::{Workspace, NO_GROUP};
use super::failure::{LoadFault, NoSolution, SolveError, Unbalanced};
use super::ldl::LdlFactor;
use super::network::Network;
use super::{Position, Solution, SolverStats, TrainLoad, POSITION_TOLERANCE_M};

/// Newton iterations before the continuation takes over.
const MAX_ITER: u32 = 40;
/// Newton iterations of one continuation step.
const MAX_ITER_CONTINUATION: u32 = 25;
/// Continuation steps (halvings included) before the state is called unsolvable.
const MAX_CONTINUATION_STEPS: u32 = 80;

/// Why a Newton run stopped without converging.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Stop {
    Singular,
    Diverged,
    MaxIter,
    /// Converged to an equilibrium that is not stable (see `Workspace::check_stable`).
    Unstable,
}

/// The solver of one network: its workspace (reused from step to step, the warm start),
/// the numeric factor, the last solution and the counters.
#[derive(Debug, Clone)]
pub(crate) struct Solver {
    work: Workspace,
    factor: LdlFactor,
    solution: Solution,
    stats: SolverStats,
}

impl Solver {
    /// A cold solver for `net`.
    pub(crate) fn new(net: &Network) -> Solver {
        Solver {
            work: Workspace::new(net),
            factor: assembly::factor_with_base(net),
            solution: Solution {
                substations: vec![Default::default(); net.substations.len()],
                conductor_stray_a: vec![0.0; net.conductors.len()],
                limiters: vec![Default::default(); net.earth.limiters.len()],
                ..Default::default()
            },
            stats: SolverStats::default(),
        }
    }

    /// A cold solver for `net` that keeps this one's counters.
    pub(crate) fn renewed(&self, net: &Network) -> Solver {
        Solver { stats: self.stats, ..Solver::new(net) }
    }

    /// Solves the load flow for this step's loads on `net` (the network this solver was
    /// made for). Warm-started from the previous step: the same index is the same load.
    pub(crate) fn solve(&mut self, net: &Network, loads: &[TrainLoad]) -> Result<&Solution, SolveError> {
        check_loads(net, loads)?;
        match self.work.run(net, &mut self.factor, loads) {
            Ok((iters, continued)) => {
                self.stats.continuations += continued as u64;
                self.work.fill_solution(net, loads, &mut self.solution);
                if let Err(off) = check_balance(&self.solution) {
                    self.work.warm = false;
                    self.work.forget_loads();
                    self.solution.converged = false;
                    return Err(SolveError::Unbalanced(off));
                }
                self.solution.iterations = iters;
                self.work.warm = true;
                self.stats.solves += 1;
                self.stats.iterations += iters as u64;
                self.stats.max_iterations = self.stats.max_iterations.max(iters);
                Ok(&self.solution)
            }
            Err(failure) => {
                self.work.warm = false;
                self.work.forget_loads();
                Err(SolveError::NoSolution(failure))
            }
        }
    }

    /// The last successful solution.
    pub(crate) fn solution(&self) -> &Solution {
        &self.solution
    }

    /// Counters over the solver's life.
    pub(crate) fn stats(&self) -> SolverStats {
        self.stats
    }

    /// Forgets the warm start: the next solve starts from the no-load state.
    pub(crate) fn reset(&mut self) {
        self.work.warm = false;
    }

    /// Contact and return potentials (V) at a point after the last successful solve.
    pub(crate) fn potential_at(&self, net: &Network, p: Position) -> (f64, f64) {
        self.work.potential_at(net, p)
    }

    /// The return's profile along span `s` after the last successful solve, stretch by
    /// stretch.
    pub(crate) fn span_stretches(&self, net: &Network, s: usize, out: &mut Vec<super::RailStretch>) {
        self.work.span_stretches(net, s, out);
    }

    /// The spans with a return node outside their range after the last successful solve.
    pub(crate) fn spans_outside(&self, net: &Network, within: &[(f64, f64)], out: &mut Vec<u32>) {
        self.work.spans_outside(net, within, out)
    }

    /// The return's nodes along span `s` after the last successful solve.
    pub(crate) fn span_nodes(&self, net: &Network, s: usize, out: &mut Vec<(f64, f64)>) {
        self.work.span_nodes(net, s, out)
    }

    /// γ of span `s`'s return (1/m; 0 where it is ideal or does not leak).
    pub(crate) fn span_gamma(&self, net: &Network, s: usize) -> f64 {
        let (r, g) = earth::span_return(net, s);
        super::leaky::gamma(r, g)
    }

    /// The contact currents of the spans and links after the last successful solve (A).
    pub(crate) fn contact_currents(&self, net: &Network, spans: &mut [f64], links: &mut [f64]) {
        self.work.span_contact_currents(net, spans);
        self.work.link_contact_currents(net, links);
    }
}

/// Relative tolerance of the balance every accepted solution keeps: the substations'
/// currents into the line equal the loads' currents, and their power into the line equals
/// the loads' line power plus the conductors' losses, to this fraction of what is
/// exchanged (plus 1 µA and 1 mW).
pub const BALANCE_TOLERANCE: f64 = 1e-6;

/// Kirchhoff over the whole network, from the elements' own currents and powers (not from
/// the node mismatches, which the conductances' rounding may hide): a solution that does
/// not balance is an error, never an answer.
fn check_balance(sol: &Solution) -> Result<(), Unbalanced> {
    let (mut current_a, mut current_scale_a) = (0.0, 0.0);
    let wires_w = sol.conductor_loss_w + sol.earth_loss_w;
    let (mut power_w, mut power_scale_w) = (-wires_w, wires_w.abs());
    for s in &sol.substations {
        current_a += s.current_a;
        current_scale_a += s.current_a.abs();
        power_w += s.voltage_v * s.current_a;
        power_scale_w += (s.voltage_v * s.current_a).abs();
    }
    for t in &sol.trains {
        current_a -= t.current_a;
        current_scale_a += t.current_a.abs();
        power_w -= t.line_power_w;
        power_scale_w += t.line_power_w.abs();
    }
    let off = Unbalanced { current_a, current_scale_a, power_w, power_scale_w };
    let ok = current_a.abs() <= BALANCE_TOLERANCE * current_scale_a + 1e-6
        && power_w.abs() <= BALANCE_TOLERANCE * power_scale_w + 1e-3;
    if ok {
        Ok(())
    } else {
        Err(off)
    }
}

/// Checks every load (strings are made only on the error path, by the caller).
fn check_loads(net: &Network, loads: &[TrainLoad]) -> Result<(), SolveError> {
    for (load, t) in loads.iter().enumerate() {
        check_load(net, t).map_err(|fault| SolveError::InvalidLoad { load, fault })?;
    }
    Ok(())
}

fn check_load(net: &Network, t: &TrainLoad) -> Result<(), LoadFault> {
    let Some(c) = net.conductors.get(t.at.conductor) else {
        return Err(LoadFault::NoConductor { at: t.at, conductor_count: net.conductors.len() });
    };
    if !(t.at.offset_m >= -POSITION_TOLERANCE_M && t.at.offset_m <= c.length_m + POSITION_TOLERANCE_M) {
        return Err(LoadFault::OffConductor { at: t.at, length_m: c.length_m });
    }
    if !t.power_w.is_finite() {
        return Err(LoadFault::PowerNotFinite { power_w: t.power_w });
    }
    if !(t.max_voltage_v > 0.0) {
        return Err(LoadFault::MaxVoltageNotPositive { max_voltage_v: t.max_voltage_v });
    }
    if let Some(l) = t.traction_limit {
        let power_ok = |w: f64| w >= 0.0 && w.is_finite();
        if !(l.u_zero_v >= 0.0
            && l.u_full_v > l.u_zero_v
            && l.u_full_v.is_finite()
            && power_ok(l.unlimited_w)
            && l.full_power_w.is_none_or(power_ok))
        {
            return Err(LoadFault::TractionLimit(l));
        }
    }
    if let Some(sp) = t.support {
        let ok = sp.hold_min_voltage_v >= 0.0
            && sp.hold_min_voltage_v.is_finite()
            && sp.max_support_w >= 0.0
            && sp.max_support_w.is_finite()
            && sp.max_absorb_w >= 0.0
            && sp.max_absorb_w.is_finite()
            && sp.absorb_above_v > sp.hold_min_voltage_v;
        if !ok {
            return Err(LoadFault::Support(sp));
        }
    }
    Ok(())
}

impl Workspace {
    /// The stable state of this step's loads, tried in order: Newton from the previous
    /// step's state (its branch, while it exists); Newton from the no-load voltages; the
    /// descent from the no-load voltages (`descent.rs`) finished by Newton; the
    /// continuation on the load scale. Each must end on a stable state. Returns
    /// (iterations, whether the continuation ran).
    fn run(&mut self, net: &Network, factor: &mut LdlFactor, loads: &[TrainLoad]) -> Result<(u32, bool), NoSolution> {
        let mut total = 0;
        if self.warm {
            self.place(net, loads);
            self.mu = 1.0;
            if self.newton(net, factor, loads, MAX_ITER, &mut total).is_ok() {
                return Ok((total, false));
            }
        }
        self.start_cold(net, loads);
        self.mu = 1.0;
        if self.newton(net, factor, loads, MAX_ITER, &mut total).is_ok() {
            return Ok((total, false));
        }
        self.start_cold(net, loads);
        if self.descend(net, factor, loads, &mut total).is_ok()
            && self.newton(net, factor, loads, MAX_ITER, &mut total).is_ok()
        {
            return Ok((total, false));
        }
        self.continuation(net, factor, loads, &mut total)?;
        Ok((total, true))
    }

    /// The no-load potentials, every load free and without memo: what a cold solve starts
    /// from.
    fn start_cold(&mut self, net: &Network, loads: &[TrainLoad]) {
        self.fixed.v.copy_from_slice(&net.no_load_potential_v);
        for m in &mut self.loads {
            m.warm = false;
            m.state = Limit::Free;
        }
        self.place(net, loads);
    }

    /// Continuation on the load scale from the no-load state: it follows the high-voltage
    /// branch and tells a hard case from a state beyond the line's capacity.
    fn continuation(
        &mut self,
        net: &Network,
        factor: &mut LdlFactor,
        loads: &[TrainLoad],
        total: &mut u32,
    ) -> Result<(), NoSolution> {
        let mut steps = 1;
        self.start_cold(net, loads);
        self.mu = 0.0;
        if self.newton(net, factor, loads, MAX_ITER, total).is_err() {
            return Err(self.diagnose(net, loads, 0.0, false));
        }
        self.backup();
        let (mut mu_ok, mut h) = (0.0f64, 0.25f64);
        while mu_ok < 1.0 {
            self.mu = (mu_ok + h).min(1.0);
            match self.newton(net, factor, loads, MAX_ITER_CONTINUATION, total) {
                Ok(()) => {
                    mu_ok = self.mu;
                    self.backup();
                    h = (h * 2.0).min(1.0);
                }
                Err(stop) => {
                    let last_up = stop == Stop::Diverged && self.diverged_up;
                    self.restore();
                    h *= 0.5;
                    steps += 1;
                    if h < 1e-4 || steps > MAX_CONTINUATION_STEPS {
                        self.mu = mu_ok;
                        return Err(self.diagnose(net, loads, mu_ok, last_up));
                    }
                }
            }
        }
        Ok(())
    }

    /// Names the weak point at the last feasible load scale `mu_ok` (the restored state):
    /// the load at the lowest voltage (the highest when regeneration cannot be absorbed,
    /// `up`) and the substation feeding the most.
    fn diagnose(&mut self, net: &Network, loads: &[TrainLoad], mu_ok: f64, up: bool) -> NoSolution {
        self.mu = mu_ok;
        self.evaluate(net, loads);
        let mut demand = 0.0;
        let mut regen = 0.0;
        for t in loads {
            if t.power_w > 0.0 {
                demand += t.power_w;
            } else {
                regen -= t.power_w;
            }
        }
        let cannot_absorb = up || (demand == 0.0 && regen > 0.0);
        let mut worst = None;
        let mut worst_u = if cannot_absorb { f64::NEG_INFINITY } else { f64::INFINITY };
        for (i, t) in loads.iter().enumerate() {
            let g = self.load_group[i];
            if g == NO_GROUP || (t.power_w > 0.0) == cannot_absorb || t.power_w == 0.0 {
                continue;
            }
            let u = self.group_voltage(net, g as usize);
            if (cannot_absorb && u > worst_u) || (!cannot_absorb && u < worst_u) {
                worst_u = u;
                worst = Some((i, t.at));
            }
        }
        let mut main_substation = None;
        let mut best_i = 0.0;
        for (s, f) in self.feeds.iter().enumerate() {
            if net.feeds[s].active && f.current_a.abs() > best_i {
                best_i = f.current_a.abs();
                main_substation = Some(s);
            }
        }
        NoSolution {
            demand_w: demand,
            regeneration_w: regen,
            feasible_fraction: mu_ok,
            weakest_load: worst,
            main_substation,
            cannot_absorb,
        }
    }
}
