//! The descent: a way to a stable state from anywhere, when Newton's method from the
//! previous step and from the no-load voltages has found none.
//!
//! The current mismatch of the network is the gradient of one function of the potentials,
//! its co-content E: ½·g·ΔU² per conductor and link, ∫ I dU per load, −∫ I dU per
//! substation (`laws::load_energy`, `laws::substation_energy`). A stable operating point
//! is a local minimum of E (its Hessian, the Jacobian, positive definite); an unstable
//! equilibrium (a line floating with every source blocked, the low branch beyond a voltage
//! collapse) is a saddle. Newton's method finds any zero of the gradient; this modified
//! Newton method goes down E only: the Jacobian plus a shift on its diagonal that keeps it
//! positive definite (a pseudo-transient step: the shift is a capacitance per node over a
//! time step), and a backtracking line search that asks E to decrease. Its path from the
//! no-load voltages is the one a transient settling from no load takes, only faster.
//!
//! The laws' kinks (the voltage clamps and holds) are taken as they are, no active set: the
//! descent only brings the state near the minimum; Newton's method with its active set
//! finishes there.

use super::super::ldl::LdlFactor;
use super::super::network::Network;
use super::super::TrainLoad;
use super::laws::{load_current, piecewise_member, substation_energy};
use super::workspace::Workspace;
use super::Stop;

/// Descent iterations before handing over to Newton's method.
const MAX_DESCENT_ITER: u32 = 200;
/// How near (relative) a group's voltage must be to a clamp or hold for Newton's method to
/// start holding it after the descent: the descent approaches a minimum on a kink only up
/// to the resolution of its line search.
const KINK_MARGIN: f64 = 1e-6;
/// Full, unshifted steps in a row after which the state is in Newton's basin.
const NEWTON_BASIN_STEPS: u32 = 2;

impl Workspace {
    /// Goes down the co-content from the present state (every group free) until Newton's
    /// method can take over: a full unshifted step twice in a row, a converged mismatch, or
    /// no further decrease. `total` counts the iterations of the whole solve.
    pub(super) fn descend(
        &mut self,
        net: &Network,
        factor: &mut LdlFactor,
        loads: &[TrainLoad],
        total: &mut u32,
    ) -> Result<(), Stop> {
        let mut shift = 0.0f64;
        let mut in_basin = 0;
        let g_max = self.largest_conductance(net);
        let result = (|| {
            for _ in 0..MAX_DESCENT_ITER {
                self.evaluate_piecewise(net, loads);
                let (mx, _) = self.residual(net);
                if !mx.is_finite() {
                    return Err(Stop::Diverged);
                }
                if mx <= self.tolerance(net) || in_basin >= NEWTON_BASIN_STEPS {
                    return Ok(());
                }
                shift = self.positive_definite_step(net, factor, shift)?;
                *total += 1;
                let Some(full) = self.energy_line_search(net, loads) else { return Ok(()) };
                self.check_divergence(net)?;
                if full {
                    shift *= 0.25;
                    if shift < 1e-9 * g_max {
                        shift = 0.0;
                    }
                }
                in_basin = if full && shift == 0.0 { in_basin + 1 } else { 0 };
            }
            Ok(())
        })();
        self.shift_s = 0.0;
        if result.is_ok() {
            self.enter_limits_near(net, loads, KINK_MARGIN);
        }
        result
    }

    /// Largest conductance of this step's system (S): the fixed one's and the segments';
    /// the scale of the shift.
    fn largest_conductance(&self, net: &Network) -> f64 {
        let mut g_max = net.max_conductance_s;
        for n in 0..self.n_chain {
            g_max = g_max.max(self.chain.gc[n]).max(self.chain.gr[n]);
        }
        for sp in &self.spans {
            if sp.count > 0 {
                g_max = g_max.max(sp.last_contact_s).max(sp.last_return_s);
            }
        }
        g_max
    }

    /// A Newton step on the Jacobian shifted by at least `shift` (S) so that it is positive
    /// definite; returns the shift used.
    fn positive_definite_step(&mut self, net: &Network, factor: &mut LdlFactor, mut shift: f64) -> Result<f64, Stop> {
        // The scale of the shift: the loads' own conductances, which make the Jacobian
        // indefinite (a constant-power load's dI/dU is −P/U²).
        let load_s = self.groups.iter().map(|g| g.conductance_s.abs()).sum::<f64>().max(1e-9);
        for _ in 0..60 {
            self.shift_s = shift;
            if self.newton_step(net, factor).is_ok() && self.stable {
                return Ok(shift);
            }
            shift = (4.0 * shift).max(1e-3 * load_s);
        }
        Err(Stop::Singular)
    }

    /// Backtracking along the step until E decreases enough (Armijo); `None` when it does
    /// not decrease at all (the minimum is as near as rounding allows), else whether the
    /// full step was taken.
    fn energy_line_search(&mut self, net: &Network, loads: &[TrainLoad]) -> Option<bool> {
        let e0 = self.energy(net, loads);
        let slope = self.gradient_along_step();
        if !(slope < 0.0) {
            return None;
        }
        let mut theta = self.positive_step(net);
        self.save_for_line_search();
        for _ in 0..40 {
            self.step_by(theta);
            self.evaluate_piecewise(net, loads);
            let e = self.energy(net, loads);
            if e <= e0 + 1e-4 * theta * slope {
                return Some(theta == 1.0);
            }
            theta *= 0.5;
        }
        self.step_by(0.0);
        None
    }

    /// ∇E · Δ: the mismatch times the step, over every unknown (W).
    fn gradient_along_step(&self) -> f64 {
        let mut s = 0.0;
        for (f, d) in self.fixed.f.iter().zip(&self.fixed.dx) {
            s += f * d;
        }
        for n in 0..self.n_chain {
            s += self.chain.fc[n] * self.chain.dzc[n] + self.chain.fr[n] * self.chain.dzr[n];
        }
        s
    }

    /// Each group's current and dI/dU by the piecewise laws at its voltage, no active set.
    fn evaluate_piecewise(&mut self, net: &Network, loads: &[TrainLoad]) {
        let floor = 1e-6 * net.voltage_scale_v;
        let mut iscale: f64 = 1.0;
        for g in 0..self.groups.len() {
            let u = self.group_voltage(net, g);
            let grp = &self.groups[g];
            let (mut cur, mut dcur) = (0.0, 0.0);
            for q in grp.first..grp.end {
                let t = &loads[self.order[q as usize] as usize];
                let (p, _) = piecewise_member(t, grp.hold_v, self.mu, u, floor);
                let (i, di, _) = load_current(t, p, self.mu, u, floor);
                cur += i;
                dcur += di;
            }
            iscale = iscale.max(cur.abs());
            self.groups[g].current_a = cur;
            self.groups[g].conductance_s = dcur;
        }
        self.i_scale = iscale;
        self.evaluate_substations(net);
    }

    /// The network's co-content at the present potentials (W).
    fn energy(&self, net: &Network, loads: &[TrainLoad]) -> f64 {
        let floor = 1e-6 * net.voltage_scale_v;
        let mut e = 0.5 * self.conductor_loss(net) + self.earth_energy(net);
        for (s, sub) in net.substations.iter().enumerate() {
            if net.feeds[s].active {
                e += substation_energy(sub, net.point_voltage(&self.fixed.v, net.feeds[s].point as usize));
            }
        }
        for g in 0..self.groups.len() {
            let u = self.group_voltage(net, g);
            let grp = &self.groups[g];
            for q in grp.first..grp.end {
                let t = &loads[self.order[q as usize] as usize];
                e += piecewise_member(t, grp.hold_v, self.mu, u, floor).1;
            }
        }
        e
    }
}
