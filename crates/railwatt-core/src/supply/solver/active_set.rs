//! The active set of the piecewise loads: when a group's voltage reaches a limit its set
//! holds the limit (a constraint with current λ), and when λ leaves the band the set's
//! powers allow, the set sits at the band's end.

use super::super::network::Network;
use super::super::TrainLoad;
use super::laws::{band, load_current, upper_clamp, Limit};
use super::workspace::Workspace;

impl Workspace {
    /// The active set's voltage and its current range there, for group `g`'s present state.
    pub(super) fn set_range(&mut self, net: &Network, g: usize, loads: &[TrainLoad]) {
        let floor = 1e-6 * net.voltage_scale_v;
        let grp = &self.groups[g];
        let u = if grp.state.is_upper() { grp.clamp_v } else { grp.hold_v };
        let (mut lo, mut hi) = (0.0, 0.0);
        for q in grp.first..grp.end {
            let t = &loads[self.order[q as usize] as usize];
            if grp.in_active_set(t) {
                let (plo, phi) = band(t, grp.state);
                lo += load_current(t, plo * self.mu, self.mu, u, floor).0;
                hi += load_current(t, phi * self.mu, self.mu, u, floor).0;
            }
        }
        let grp = &mut self.groups[g];
        grp.target_v = u;
        grp.lam_lo = lo;
        grp.lam_hi = hi;
    }

    /// Active-set changes for voltage-limited groups; true when any changed.
    pub(super) fn update_states(&mut self, net: &Network, loads: &[TrainLoad]) -> bool {
        let mut changed = false;
        for g in 0..self.groups.len() {
            let (cu, hu) = (self.groups[g].clamp_v, self.groups[g].hold_v);
            if !cu.is_finite() && !hu.is_finite() {
                continue;
            }
            let u = self.group_voltage(net, g);
            changed |= if self.groups[g].state == Limit::Free {
                self.enter_limit(net, g, u, 0.0, loads) || self.level_down(g, u, loads)
            } else {
                self.set_range(net, g, loads);
                self.leave_or_switch(g, u, loads)
            };
        }
        changed
    }

    /// Every free group at, or within `margin` (relative) of, a limit starts holding it: the
    /// start Newton's method needs at a minimum of the co-content on a kink, where the
    /// descent ends.
    /// The group's level is the lowest clamp at or above its voltage (the ones below it are
    /// taken whole), or, above them all, the highest with its set off.
    pub(super) fn enter_limits_near(&mut self, net: &Network, loads: &[TrainLoad], margin: f64) {
        for g in 0..self.groups.len() {
            if self.groups[g].state != Limit::Free {
                continue;
            }
            let u = self.group_voltage(net, g);
            let floor_v = u * (1.0 - margin);
            if self.groups[g].clamp_v < floor_v {
                match self.levels_around(g, floor_v, loads) {
                    (Some(level), _) => self.groups[g].clamp_v = level,
                    (None, Some(top)) => {
                        self.groups[g].clamp_v = top;
                        self.groups[g].state = Limit::Off;
                        continue;
                    }
                    (None, None) => {}
                }
            }
            self.enter_limit(net, g, u, margin, loads);
        }
    }

    /// A free group at voltage `u` beyond a limit (or within `margin` of it, relative)
    /// starts holding it, from its set's present current. True when it did.
    fn enter_limit(&mut self, net: &Network, g: usize, u: f64, margin: f64, loads: &[TrainLoad]) -> bool {
        let floor = 1e-6 * net.voltage_scale_v;
        let (cu, hu) = (self.groups[g].clamp_v, self.groups[g].hold_v);
        let next = if u > cu * (1.0 - margin) {
            Limit::Clamped
        } else if u < hu * (1.0 + margin) {
            Limit::Hold
        } else {
            return false;
        };
        self.groups[g].state = next;
        self.set_range(net, g, loads);
        let grp = &mut self.groups[g];
        let mut lam = 0.0;
        for q in grp.first..grp.end {
            let t = &loads[self.order[q as usize] as usize];
            if grp.in_active_set(t) {
                lam += load_current(t, t.power_w * self.mu, self.mu, u, floor).0;
            }
        }
        grp.lambda = lam;
        true
    }

    /// The member clamps of group `g` just above and just below `v` (V), if any: the next
    /// levels.
    fn levels_around(&self, g: usize, v: f64, loads: &[TrainLoad]) -> (Option<f64>, Option<f64>) {
        let grp = &self.groups[g];
        let (mut above, mut below) = (None::<f64>, None::<f64>);
        for q in grp.first..grp.end {
            if let Some((c, _)) = upper_clamp(&loads[self.order[q as usize] as usize]) {
                if c > v {
                    above = Some(above.map_or(c, |a| a.min(c)));
                } else if c < v {
                    below = Some(below.map_or(c, |b| b.max(c)));
                }
            }
        }
        (above, below)
    }

    /// A free group above its lowest level whose voltage `u` fell below the level under its
    /// own: back to that level, its set at the band's end (then taking the constraint
    /// back). True when it did.
    fn level_down(&mut self, g: usize, u: f64, loads: &[TrainLoad]) -> bool {
        // A group's level is one of its members' clamps: with one member, none is below it.
        if self.groups[g].end - self.groups[g].first < 2 {
            return false;
        }
        let Some(below) = self.levels_around(g, self.groups[g].clamp_v, loads).1 else { return false };
        if u >= below * (1.0 - 1e-9) {
            return false;
        }
        let grp = &mut self.groups[g];
        grp.clamp_v = below;
        grp.state = Limit::Off;
        grp.lambda = 0.0;
        true
    }

    /// A group in a limit state at voltage `u` (its range just set): frees its constraint,
    /// moves to the band's end (or, for a clamp, up to the next level), or takes the
    /// constraint back. True when it changed.
    fn leave_or_switch(&mut self, g: usize, u: f64, loads: &[TrainLoad]) -> bool {
        let above = self.levels_around(g, self.groups[g].clamp_v, loads).0;
        let grp = &mut self.groups[g];
        let (cu, hu) = (grp.clamp_v, grp.hold_v);
        let tol = 1e-9 * grp.lam_lo.abs().max(grp.lam_hi.abs()).max(1.0);
        let (next, lambda) = match grp.state {
            // Only a clearly larger current means the line is above the limit by itself; at
            // the band's end the set still holds its limit.
            Limit::Clamped if grp.lambda < grp.lam_lo - tol => (Limit::Free, grp.lambda),
            Limit::Clamped if grp.lambda > grp.lam_hi + 1e3 * tol => match above {
                // Its set has taken all it can: the next level's set holds next.
                Some(level) => {
                    grp.clamp_v = level;
                    (Limit::Free, 0.0)
                }
                None => (Limit::Off, 0.0),
            },
            Limit::Off if u < cu - 1e-9 * cu => (Limit::Clamped, grp.lam_hi),
            // The mirror image: drawing more than the base means the voltage holds by
            // itself; less than the band allows means the support is exhausted.
            Limit::Hold if grp.lambda > grp.lam_hi + tol => (Limit::Free, grp.lambda),
            Limit::Hold if grp.lambda < grp.lam_lo - 1e3 * tol => (Limit::Short, 0.0),
            Limit::Short if u > hu + 1e-9 * hu => (Limit::Hold, grp.lam_lo),
            _ => return false,
        };
        grp.state = next;
        grp.lambda = lambda;
        true
    }
}
