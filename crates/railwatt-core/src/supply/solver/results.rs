//! From the solved state to results: per load and per substation, the losses, the memo of
//! each load for the next step's warm start, and potentials anywhere on the network.

use super::super::leaky;
use super::super::network::{pot, Network};
use super::super::{Position, Solution, SubstationResult, SubstationState, TrainLoad, TrainResult, TrainState};
use super::laws::{band, load_current, saturated, substation_current, Limit};
use super::workspace::{Group, LoadMemo, Workspace, NO_GROUP};

impl Workspace {
    /// Results per load and substation, losses, and the memo for the next step.
    pub(super) fn fill_solution(&mut self, net: &Network, loads: &[TrainLoad], sol: &mut Solution) {
        let floor = 1e-6 * net.voltage_scale_v;
        sol.trains.clear();
        sol.trains.resize(loads.len(), TrainResult::default());
        for (i, t) in loads.iter().enumerate() {
            let g = self.load_group[i];
            if g == NO_GROUP {
                sol.trains[i] = TrainResult {
                    resistor_power_w: (-t.power_w).max(0.0),
                    effective_power_w: t.power_w.min(0.0),
                    state: TrainState::Unsupplied,
                    ..Default::default()
                };
                self.loads[i].warm = false;
                continue;
            }
            let g = g as usize;
            let grp = &self.groups[g];
            let u = self.group_voltage(net, g);
            sol.trains[i] = if saturated(t, grp.clamp_v) {
                // Below the group's level: its whole band taken, as a set that is off.
                limited_result(t, &Group { state: Limit::Off, ..*grp }, u, floor)
            } else if grp.in_active_set(t) {
                limited_result(t, grp, u, floor)
            } else {
                free_result(t, u, floor)
            };
            let (contact_v, return_v) = if g < self.n_chain {
                (self.chain.zc[g], self.chain.zr[g])
            } else {
                let p = &net.points[grp.fp as usize];
                (pot(&self.fixed.v, p.contact), pot(&self.fixed.v, p.ret))
            };
            sol.trains[i].rail_potential_v = return_v;
            self.loads[i] = LoadMemo { contact_v, return_v, warm: true, state: grp.state, level_v: grp.clamp_v };
        }
        self.fill_substations(net, sol);
        sol.conductor_loss_w = self.conductor_loss(net);
        self.fill_earth(net, sol);
        sol.max_mismatch_a = self.last_mismatch;
        sol.converged = true;
    }

    /// Per substation: voltage, current, power and loss; their total loss.
    fn fill_substations(&self, net: &Network, sol: &mut Solution) {
        sol.substations.clear();
        sol.substations.resize(net.substations.len(), SubstationResult::default());
        let mut sub_loss = 0.0;
        for (s, sub) in net.substations.iter().enumerate() {
            let u = net.point_voltage(&self.fixed.v, net.feeds[s].point as usize);
            if !net.feeds[s].active {
                sol.substations[s] =
                    SubstationResult { voltage_v: u, state: SubstationState::OutOfService, ..Default::default() };
                continue;
            }
            let (i, _, state) = substation_current(sub, u);
            let ohm = match sub.inverter {
                Some(inv) if i < 0.0 => inv.resistance_ohm,
                _ => sub.internal_ohm,
            };
            let loss = i * i * ohm;
            sub_loss += loss;
            sol.substations[s] = SubstationResult {
                voltage_v: u,
                current_a: i,
                power_w: u * i + loss,
                loss_w: loss,
                state,
                ..Default::default()
            };
        }
        sol.substation_loss_w = sub_loss;
    }

    /// Power lost in contact lines, rails and resistive links (W).
    pub(super) fn conductor_loss(&self, net: &Network) -> f64 {
        let v = &self.fixed.v;
        let ch = &self.chain;
        let mut loss = 0.0;
        for (s, span) in net.spans.iter().enumerate() {
            let [ca, ra, cb, rb] = span.vars;
            let sp = self.spans[s];
            if sp.count == 0 {
                let dc = pot(v, ca) - pot(v, cb);
                let dr = pot(v, ra) - pot(v, rb);
                loss += span.contact_s * dc * dc + span.return_s * dr * dr;
                continue;
            }
            let first = sp.first as usize;
            let (mut pc, mut pr) = (pot(v, ca), pot(v, ra));
            for n in first..first + sp.count as usize {
                let (dc, dr) = (pc - ch.zc[n], pr - ch.zr[n]);
                loss += ch.gc[n] * dc * dc + ch.gr[n] * dr * dr;
                pc = ch.zc[n];
                pr = ch.zr[n];
            }
            let (dc, dr) = (pc - pot(v, cb), pr - pot(v, rb));
            loss += sp.last_contact_s * dc * dc + sp.last_return_s * dr * dr;
        }
        for b in &net.branches {
            let d = pot(v, b.a) - pot(v, b.b);
            loss += b.conductance_s * d * d;
        }
        loss
    }

    /// Contact and return potentials (V) at `p` after the last successful solve; (0, 0)
    /// before one, for unfed parts and for positions outside the network.
    pub(super) fn potential_at(&self, net: &Network, p: Position) -> (f64, f64) {
        let Some(cond) = net.conductors.get(p.conductor) else { return (0.0, 0.0) };
        if !self.warm || !p.offset_m.is_finite() {
            return (0.0, 0.0);
        }
        let x = p.offset_m.clamp(0.0, cond.length_m);
        let pts = &net.points[net.points_of(p.conductor)];
        let j = pts.partition_point(|q| q.offset_m <= x).clamp(1, pts.len() - 1);
        let s = net.conductor_spans[p.conductor] as usize + j - 1;
        let span = &net.spans[s];
        let a = span.a as usize;
        let [ca, ra, cb, rb] = span.vars;
        let (v, ch, sp) = (&self.fixed.v, &self.chain, self.spans[s]);
        // The return's profile between two nodes: linear without leakage, else that of a
        // leaky line (`leaky::potential`).
        let (r, g) =
            if span.ideal.ret() { (0.0, 0.0) } else { (cond.return_ohm_per_m, net.return_earth_s_per_m[p.conductor]) };
        let ret = |r0: f64, r1: f64, x0: f64, x1: f64| leaky::potential(r0, r1, r, g, x1 - x0, x - x0);
        // Walk the span's nodes: between two nodes the contact potential is linear in position.
        let (mut x0, mut c0, mut r0) = (net.points[a].offset_m, pot(v, ca), pot(v, ra));
        let first = sp.first as usize;
        for n in first..first + sp.count as usize {
            let xn = ch.x_m[n];
            if xn >= x {
                let f = if xn > x0 { (x - x0) / (xn - x0) } else { 0.0 };
                return (c0 + f * (ch.zc[n] - c0), ret(r0, ch.zr[n], x0, xn));
            }
            (x0, c0, r0) = (xn, ch.zc[n], ch.zr[n]);
        }
        let xb = net.points[a + 1].offset_m;
        let (c1, r1) = (pot(v, cb), pot(v, rb));
        let f = if xb > x0 { (x - x0) / (xb - x0) } else { 0.0 };
        (c0 + f * (c1 - c0), ret(r0, r1, x0, xb))
    }
}

/// The result of a load outside its group's active set, at voltage `u`: its own power,
/// reduced only by its traction limitation.
fn free_result(t: &TrainLoad, u: f64, floor: f64) -> TrainResult {
    let (cur, _, pe) = load_current(t, t.power_w, 1.0, u, floor);
    // Limited: less than its own power, or less than its limitation's full power (a load
    // that drew less once its motion was reduced is still under the limitation).
    let full = t.traction_limit.and_then(|l| l.full_power_w).map_or(t.power_w, |f| f.max(t.power_w));
    let limited = t.power_w > 0.0 && pe < full * (1.0 - 1e-12);
    TrainResult {
        voltage_v: u,
        current_a: cur,
        line_power_w: u * cur,
        resistor_power_w: 0.0,
        effective_power_w: pe,
        support_w: 0.0,
        state: if limited { TrainState::TractionLimited } else { TrainState::Normal },
        ..Default::default()
    }
}

/// The result of a load in its group's active set, at group voltage `u`: its share of the
/// constraint current (the same fraction `φ` of every member's band), or its band end.
fn limited_result(t: &TrainLoad, grp: &Group, u: f64, floor: f64) -> TrainResult {
    let (plo, phi) = band(t, grp.state);
    // Position in the band: 0 at the lower power, 1 at the upper.
    let (cur, phi_frac, pe_end) = match grp.state {
        Limit::Off => {
            let (i, _, pe) = load_current(t, phi, 1.0, u, floor);
            (i, 1.0, pe)
        }
        Limit::Short => {
            let (i, _, pe) = load_current(t, plo, 1.0, u, floor);
            (i, 0.0, pe)
        }
        _ => {
            let ilo = load_current(t, plo, 1.0, grp.target_v, floor).0;
            let ihi = load_current(t, phi, 1.0, grp.target_v, floor).0;
            let width = grp.lam_hi - grp.lam_lo;
            // The shares add up to λ exactly, so the node balance holds per element.
            let f = if width != 0.0 { (grp.lambda - grp.lam_lo) / width } else { 0.0 };
            (ilo + f * (ihi - ilo), f, f64::NAN)
        }
    };
    let line = u * cur;
    if t.power_w < 0.0 && grp.state.is_upper() {
        // Regeneration clamp: the surplus goes to the braking resistor.
        return TrainResult {
            voltage_v: u,
            current_a: cur,
            line_power_w: line,
            resistor_power_w: (-t.power_w + line).max(0.0),
            effective_power_w: t.power_w,
            support_w: 0.0,
            state: if grp.state == Limit::Clamped { TrainState::VoltageLimited } else { TrainState::Blocked },
            ..Default::default()
        };
    }
    let support_w =
        if grp.state.is_upper() { -phi_frac * (phi - t.power_w) } else { (1.0 - phi_frac) * (t.power_w - plo) };
    let limited = grp.state == Limit::Short && plo > 0.0 && pe_end < plo * (1.0 - 1e-12);
    TrainResult {
        voltage_v: u,
        current_a: cur,
        line_power_w: line,
        resistor_power_w: 0.0,
        effective_power_w: line + support_w,
        support_w,
        state: if limited { TrainState::TractionLimited } else { TrainState::Normal },
        ..Default::default()
    }
}

impl Workspace {
    /// The largest |contact current| (A) along each span after the last successful solve,
    /// into `out` (one per span): the current is constant between two nodes of the span's
    /// chain, so the largest is that of one of its segments. A segment whose contact is an
    /// ideal joint carries a current the potentials do not tell; it counts as 0.
    pub(super) fn span_contact_currents(&self, net: &Network, out: &mut [f64]) {
        let v = &self.fixed.v;
        let ch = &self.chain;
        for (s, span) in net.spans.iter().enumerate() {
            let [ca, _, cb, _] = span.vars;
            let sp = self.spans.get(s).copied().unwrap_or_default();
            if sp.count == 0 {
                out[s] = (span.contact_s * (pot(v, ca) - pot(v, cb))).abs();
                continue;
            }
            let first = sp.first as usize;
            let mut pc = pot(v, ca);
            let mut largest: f64 = 0.0;
            for n in first..first + sp.count as usize {
                largest = largest.max((ch.gc[n] * (pc - ch.zc[n])).abs());
                pc = ch.zc[n];
            }
            out[s] = largest.max((sp.last_contact_s * (pc - pot(v, cb))).abs());
        }
    }

    /// The |contact current| (A) of each resistive link after the last successful solve,
    /// into `out` (one per link); an ideal contact joint's current is not told by the
    /// potentials: 0.
    pub(super) fn link_contact_currents(&self, net: &Network, out: &mut [f64]) {
        let v = &self.fixed.v;
        // The branches are the links' resistive sides in link order, contact before return.
        let mut b = 0;
        for (l, link) in net.links.iter().enumerate() {
            out[l] = 0.0;
            if link.contact_ohm > crate::supply::IDEAL_OHM && link.contact_ohm.is_finite() {
                let br = &net.branches[b];
                out[l] = (br.conductance_s * (pot(v, br.a) - pot(v, br.b))).abs();
                b += 1;
            }
            if link.return_ohm > crate::supply::IDEAL_OHM && link.return_ohm.is_finite() {
                b += 1;
            }
        }
    }
}
