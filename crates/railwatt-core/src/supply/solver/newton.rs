//! Newton's method on the current balance at the present load scale: element currents,
//! the mismatch at every unknown, the iteration with its active-set updates, and the damped
//! line search. Where the last full step predicts that a chord step (the last factor, only
//! the right-hand sides swept again: `assembly::chord_step`) lands a thousandth inside the
//! tolerance, one takes the place of the last Newton step; it counts as an iteration.

use super::super::ldl::LdlFactor;
use super::super::network::{add_at, pot, Ideal, Network};
use super::super::TrainLoad;
use super::laws::{device_current, load_current, substation_current};
use super::workspace::Workspace;
use super::Stop;

/// Absolute and relative (to the largest element current) current mismatch accepted.
const TOL_ABS_A: f64 = 1e-7;
const TOL_REL: f64 = 1e-10;
/// Rounding floor of a node's current mismatch, per siemens of its largest conductance and
/// volt of potential: a few ulps. A vehicle millimetres from a node makes a conductance of
/// 1e7 S, whose currents cannot be summed more exactly than this.
const TOL_ROUND_PER_SV: f64 = 8.0 * f64::EPSILON;
/// Newton iterations over a whole solve (all continuation steps) before giving up.
const MAX_TOTAL_ITER: u32 = 100_000;
/// A chord step's contraction of the largest mismatch, against the last step's: about
/// twice (measured on the benchmarks' lines).
const CHORD_RATE: f64 = 2.0;
/// How far inside the tolerance a chord step must be predicted to land.
const CHORD_DEPTH: f64 = 1e-3;

impl Workspace {
    /// Newton iterations at the present load scale `mu`, at most `max_iter`; `total` counts
    /// the iterations of the whole solve.
    pub(super) fn newton(
        &mut self,
        net: &Network,
        factor: &mut LdlFactor,
        loads: &[TrainLoad],
        max_iter: u32,
        total: &mut u32,
    ) -> Result<(), Stop> {
        self.full_step = false;
        self.max_dv = f64::INFINITY;
        self.diverged_up = false;
        self.factored_current = false;
        self.evaluate(net, loads);
        let (mut mx, mut sq) = self.residual(net);
        // The last step contracted the mismatch enough for a chord step to follow it.
        let mut chord_next = false;
        for _ in 0..=max_iter {
            if self.update_states(net, loads) {
                self.evaluate(net, loads);
                (mx, sq) = self.residual(net);
                self.max_dv = f64::INFINITY;
                self.factored_current = false;
                chord_next = false;
            }
            let tol = self.tolerance(net);
            // A state entered with no current mismatch (a clamp hit by the starting point
            // itself) still has its voltage constraint to meet.
            if self.converged(net, mx, tol) && self.constraints_met(net) {
                self.last_mismatch = mx;
                return self.check_stable(net, factor);
            }
            if !mx.is_finite() {
                return Err(Stop::Diverged);
            }
            *total += 1;
            if *total > MAX_TOTAL_ITER {
                return Err(Stop::MaxIter);
            }
            if chord_next {
                self.chord_step(net, factor);
            } else {
                self.newton_step(net, factor)?;
                self.factored_current = true;
            }
            let mx_before = mx;
            (mx, sq) = self.line_search(net, loads, sq);
            self.check_divergence(net)?;
            // A chord step contracts the mismatch at about twice the rate of the Newton
            // step before it (its Jacobian is one step old): taken only where that lands
            // deep within the tolerance, as Newton's last step does, so that one chord step
            // ends the solve as precisely.
            chord_next = self.chord_allowed
                && self.full_step
                && CHORD_RATE * mx * (mx / mx_before) <= CHORD_DEPTH * self.tolerance(net)
                && self.branches_as_factored();
        }
        Err(Stop::MaxIter)
    }

    /// A solution is accepted only where it is stable: the reduced Jacobian positive
    /// definite (every pivot of its factorisation positive). That rejects the equilibria a
    /// small disturbance leaves: a line floating with every source blocked and no vehicle
    /// at a limit, and the low-voltage branch beyond a voltage collapse. The pivots are
    /// those of the last Newton step, taken at the same active set next to the solution;
    /// without one (a start that was already converged, or a state just switched), the
    /// Jacobian is factored here.
    fn check_stable(&mut self, net: &Network, factor: &mut LdlFactor) -> Result<(), Stop> {
        if !self.factored_current {
            self.newton_step(net, factor)?;
        }
        if self.stable {
            Ok(())
        } else {
            Err(Stop::Unstable)
        }
    }

    /// The current mismatch accepted at every node (A), before its rounding floor.
    pub(super) fn tolerance(&self, _net: &Network) -> f64 {
        TOL_ABS_A + TOL_REL * self.i_scale
    }

    /// Whether the largest mismatch `mx` is converged: within `tol`, or, node by node,
    /// within `tol` plus that node's rounding floor (its own conductances times a few ulps
    /// of a potential: a vehicle millimetres from a node makes a conductance of 1e7 S whose
    /// currents cannot be summed more exactly). After a full Newton step that moved
    /// nothing, a thousand times that.
    fn converged(&mut self, net: &Network, mx: f64, tol: f64) -> bool {
        if mx <= tol {
            return true;
        }
        let tiny_step = self.full_step && self.max_dv <= 1e-10 * net.voltage_scale_v;
        let accept = if tiny_step { 1e3 * tol } else { tol };
        // No node's floor exceeds that of every conductance of the step at once: beyond
        // it, the largest mismatch decides without a look at the nodes one by one.
        if mx - TOL_ROUND_PER_SV * net.voltage_scale_v * self.floor_bound_s > accept {
            return false;
        }
        let worst = self.mismatch_beyond_rounding(net);
        worst <= accept
    }

    /// The largest node mismatch less that node's rounding floor (A).
    fn mismatch_beyond_rounding(&mut self, net: &Network) -> f64 {
        let per_s = TOL_ROUND_PER_SV * net.voltage_scale_v;
        let floor = &mut self.floor_s;
        floor.clone_from(&net.incident_s);
        // A chain's end segments meet its span's ends.
        for (s, span) in net.spans.iter().enumerate() {
            let sp = self.spans[s];
            if sp.count == 0 {
                continue;
            }
            let [ca, ra, cb, rb] = span.vars;
            let first = sp.first as usize;
            add_at(floor, ca, self.chain.gc[first]);
            add_at(floor, ra, self.chain.gr[first]);
            add_at(floor, cb, sp.last_contact_s);
            add_at(floor, rb, sp.last_return_s);
        }
        let mut worst: f64 = 0.0;
        for (f, g) in self.fixed.f.iter().zip(floor.iter()) {
            worst = worst.max(f.abs() - per_s * g);
        }
        for s in 0..net.spans.len() {
            let sp = self.spans[s];
            for n in sp.first as usize..(sp.first + sp.count) as usize {
                let last = n + 1 == (sp.first + sp.count) as usize;
                let (gc2, gr2) = if last {
                    (sp.last_contact_s, sp.last_return_s)
                } else {
                    (self.chain.gc[n + 1], self.chain.gr[n + 1])
                };
                worst = worst.max(self.chain.fc[n].abs() - per_s * (self.chain.gc[n] + gc2));
                worst = worst.max(self.chain.fr[n].abs() - per_s * (self.chain.gr[n] + gr2));
            }
        }
        worst
    }

    /// Divergence: a node voltage far beyond any source means no bounded solution.
    pub(super) fn check_divergence(&mut self, net: &Network) -> Result<(), Stop> {
        let lim = 20.0 * net.voltage_scale_v;
        for g in 0..self.groups.len() {
            let u = self.group_voltage(net, g);
            if !(u.abs() < lim) {
                self.diverged_up = u > 0.0;
                return Err(Stop::Diverged);
            }
        }
        Ok(())
    }

    /// Whether every group in a voltage constraint is at its voltage.
    fn constraints_met(&self, net: &Network) -> bool {
        let tol_v = 1e-9 * net.voltage_scale_v;
        (0..self.groups.len()).all(|g| {
            !self.groups[g].state.is_constraint()
                || (self.group_voltage(net, g) - self.groups[g].target_v).abs() <= tol_v
        })
    }

    /// Element currents and derivatives at the present potentials.
    pub(super) fn evaluate(&mut self, net: &Network, loads: &[TrainLoad]) {
        let floor = 1e-6 * net.voltage_scale_v;
        let mut iscale: f64 = 1.0;
        for g in 0..self.groups.len() {
            let u = self.group_voltage(net, g);
            let grp = &self.groups[g];
            let (mut cur, mut dcur) = (0.0, 0.0);
            for q in grp.first..grp.end {
                let t = &loads[self.order[q as usize] as usize];
                let Some(p) = grp.member_power(t) else { continue };
                let (i, di, _) = load_current(t, p * self.mu, self.mu, u, floor);
                cur += i;
                dcur += di;
            }
            iscale = iscale.max(cur.abs()).max(grp.lambda.abs());
            let grp = &mut self.groups[g];
            (grp.current_a, grp.conductance_s) = (cur, dcur);
        }
        self.i_scale = iscale;
        self.evaluate_substations(net);
    }

    /// Substations' currents and Jacobian conductances at the present potentials; widens
    /// `i_scale` to their currents.
    pub(super) fn evaluate_substations(&mut self, net: &Network) {
        let mut iscale = self.i_scale;
        for (s, sub) in net.substations.iter().enumerate() {
            let feed = &mut self.feeds[s];
            if !net.feeds[s].active {
                feed.current_a = 0.0;
                feed.conductance_s = 0.0;
                continue;
            }
            let u = net.point_voltage(&self.fixed.v, net.feeds[s].point as usize);
            let (i, g, _) = substation_current(sub, u);
            feed.current_a = i;
            // A tiny conductance on blocked branches keeps an island with every source
            // blocked from making the Jacobian singular; the residual stays exact.
            feed.conductance_s = if g > 0.0 { g } else { 1e-9 / sub.internal_ohm };
            iscale = iscale.max(i.abs());
        }
        for (d, dev) in net.devices.iter().enumerate() {
            let (i, g) = if dev.active {
                let v = pot(&self.fixed.v, net.points[dev.point as usize].ret);
                let (i, g, _) = device_current(dev.law, v);
                (i, g)
            } else {
                (0.0, 0.0)
            };
            self.devices[d] = super::workspace::FeedState { current_a: i, conductance_s: g };
            iscale = iscale.max(i.abs());
        }
        self.i_scale = iscale;
    }

    /// Current mismatch at every unknown (constraint currents included); returns (largest,
    /// sum of squares).
    pub(super) fn residual(&mut self, net: &Network) -> (f64, f64) {
        // The chain nodes' mismatches are written by their spans' walks (every node is in
        // one span), the fixed unknowns' are sums over every element.
        self.fixed.f.fill(0.0);
        for s in 0..net.spans.len() {
            if self.spans[s].count == 0 {
                self.span_residual(net, s);
            } else {
                self.chain_residual(net, s);
            }
        }
        let f = &mut self.fixed.f;
        for b in &net.branches {
            let i = b.conductance_s * (pot(&self.fixed.v, b.a) - pot(&self.fixed.v, b.b));
            add_at(f, b.a, i);
            add_at(f, b.b, -i);
        }
        for s in 0..net.substations.len() {
            if net.feeds[s].active {
                let p = &net.points[net.feeds[s].point as usize];
                add_at(f, p.contact, -self.feeds[s].current_a);
                add_at(f, p.ret, self.feeds[s].current_a);
            }
        }
        if net.earthed {
            self.earth_residual(net);
        }
        self.load_residual(net);
        if self.one_sided_chain {
            self.fold_ideal_sides(net);
        }
        largest_and_squares::<true>([&self.fixed.f, &self.chain.fc, &self.chain.fr])
    }

    /// Mismatch of a span with no loads: one conductance each for its contact and return.
    fn span_residual(&mut self, net: &Network, s: usize) {
        let span = &net.spans[s];
        let [ca, ra, cb, rb] = span.vars;
        let (v, f) = (&self.fixed.v, &mut self.fixed.f);
        let ic = span.contact_s * (pot(v, ca) - pot(v, cb));
        let ir = span.return_s * (pot(v, ra) - pot(v, rb));
        add_at(f, ca, ic);
        add_at(f, cb, -ic);
        add_at(f, ra, ir);
        add_at(f, rb, -ir);
    }

    /// Mismatch along a span with chain nodes: segment by segment from end A to end B.
    fn chain_residual(&mut self, net: &Network, s: usize) {
        let [ca, ra, cb, rb] = net.spans[s].vars;
        let (v, f) = (&self.fixed.v, &mut self.fixed.f);
        let ch = &mut self.chain;
        let sp = self.spans[s];
        let first = sp.first as usize;
        let (mut pc, mut pr) = (pot(v, ca), pot(v, ra));
        for n in first..first + sp.count as usize {
            let ic = ch.gc[n] * (pc - ch.zc[n]);
            let ir = ch.gr[n] * (pr - ch.zr[n]);
            if n == first {
                add_at(f, ca, ic);
                add_at(f, ra, ir);
            } else {
                ch.fc[n - 1] += ic;
                ch.fr[n - 1] += ir;
            }
            // The node's first term.
            ch.fc[n] = -ic;
            ch.fr[n] = -ir;
            pc = ch.zc[n];
            pr = ch.zr[n];
        }
        let last = first + sp.count as usize - 1;
        let ic = sp.last_contact_s * (pc - pot(v, cb));
        let ir = sp.last_return_s * (pr - pot(v, rb));
        ch.fc[last] += ic;
        ch.fr[last] += ir;
        add_at(f, cb, -ic);
        add_at(f, rb, -ir);
    }

    /// The currents into earth: the leakage shunts of spans and chain segments, and the
    /// devices.
    fn earth_residual(&mut self, net: &Network) {
        let (v, f, ch) = (&self.fixed.v, &mut self.fixed.f, &mut self.chain);
        // The shunts as gathered at the placement (`gather_earth_shunts`).
        for (&i, &g) in self.earth_unknowns.iter().zip(&self.earth_shunt_s) {
            add_at(f, i, g * pot(v, i));
        }
        for ((fr, zr), g) in ch.fr.iter_mut().zip(&ch.zr).zip(&self.chain_shunt_s) {
            *fr += g * zr;
        }
        for (d, dev) in net.devices.iter().enumerate() {
            if dev.active {
                add_at(f, net.points[dev.point as usize].ret, self.devices[d].current_a);
            }
        }
    }

    /// On a span with an ideal side, the chain nodes' currents on that side flow into its
    /// one unknown: their mismatch is that unknown's.
    fn fold_ideal_sides(&mut self, net: &Network) {
        for s in 0..net.spans.len() {
            let sp = self.spans[s];
            let span = &net.spans[s];
            if sp.count == 0 || !matches!(span.ideal, Ideal::Contact | Ideal::Return) {
                continue;
            }
            let [ca, ra, _, _] = span.vars;
            for n in sp.first as usize..(sp.first + sp.count) as usize {
                if span.ideal == Ideal::Return {
                    add_at(&mut self.fixed.f, ra, self.chain.fr[n]);
                    self.chain.fr[n] = 0.0;
                } else {
                    add_at(&mut self.fixed.f, ca, self.chain.fc[n]);
                    self.chain.fc[n] = 0.0;
                }
            }
        }
    }

    /// The loads' currents (and constraint currents) at their nodes.
    fn load_residual(&mut self, net: &Network) {
        for g in 0..self.groups.len() {
            let grp = &self.groups[g];
            let i = grp.current_a + if grp.state.is_constraint() { grp.lambda } else { 0.0 };
            if g < self.n_chain {
                self.chain.fc[g] += i;
                self.chain.fr[g] -= i;
            } else {
                let p = &net.points[grp.fp as usize];
                add_at(&mut self.fixed.f, p.contact, i);
                add_at(&mut self.fixed.f, p.ret, -i);
            }
        }
    }

    /// Damped update: keeps voltages positive and backtracks until the mismatch decreases
    /// from `sq0` (sum of squares). Returns the new (largest, sum of squares).
    fn line_search(&mut self, net: &Network, loads: &[TrainLoad], sq0: f64) -> (f64, f64) {
        let mut theta = self.positive_step(net);
        self.save_for_line_search();
        let mut out = (0.0, 0.0);
        for attempt in 0..12 {
            self.step_by(theta);
            self.evaluate(net, loads);
            out = self.residual(net);
            if out.1 <= (1.0 - 1e-4 * theta) * sq0 || attempt == 11 || !sq0.is_finite() {
                break;
            }
            theta *= 0.5;
        }
        self.full_step = theta == 1.0;
        out
    }

    /// Keeps the potentials and constraint currents the step starts from.
    pub(super) fn save_for_line_search(&mut self) {
        self.fixed.v_old.clone_from(&self.fixed.v);
        self.chain.zc_old.clone_from(&self.chain.zc);
        self.chain.zr_old.clone_from(&self.chain.zr);
        for g in self.groups.iter_mut() {
            g.lambda_old = g.lambda;
        }
    }

    /// The largest step fraction (at most 1) that keeps every positive node voltage above a
    /// fifth of itself; sets `max_dv`.
    pub(super) fn positive_step(&mut self, net: &Network) -> f64 {
        let mut theta: f64 = 1.0;
        let mut max_dv: f64 = 0.0;
        for g in 0..self.groups.len() {
            let (u, du) = if g < self.n_chain {
                (self.chain.zc[g] - self.chain.zr[g], self.chain.dzc[g] - self.chain.dzr[g])
            } else {
                let fp = self.groups[g].fp as usize;
                (net.point_voltage(&self.fixed.v, fp), net.point_voltage(&self.fixed.dx, fp))
            };
            max_dv = max_dv.max(du.abs());
            if u > 0.0 && u + du < 0.2 * u {
                theta = theta.min(0.8 * u / -du);
            }
        }
        let (largest, _) = largest_and_squares::<false>([&self.fixed.dx, &self.chain.dzc, &self.chain.dzr]);
        self.max_dv = max_dv.max(largest);
        theta
    }

    /// Potentials and constraint currents at fraction `theta` of the Newton step.
    pub(super) fn step_by(&mut self, theta: f64) {
        let fx = &mut self.fixed;
        for i in 0..fx.v.len() {
            fx.v[i] = fx.v_old[i] + theta * fx.dx[i];
        }
        let ch = &mut self.chain;
        for n in 0..self.n_chain {
            ch.zc[n] = ch.zc_old[n] + theta * ch.dzc[n];
            ch.zr[n] = ch.zr_old[n] + theta * ch.dzr[n];
        }
        for g in self.groups.iter_mut() {
            if g.state.is_constraint() {
                g.lambda = g.lambda_old + theta * (g.lambda_new - g.lambda_old);
            }
        }
    }
}

/// The largest |v| over `parts` (a NaN passed over, as `f64::max`) and, with `SQUARES`, the
/// sum of their squares (else 0). In four partial maxima and sums, one per lane of four
/// values: a single running sum waits on each addition before the next, four overlap (a
/// plain loop per array; a chained iterator is several times slower here).
fn largest_and_squares<const SQUARES: bool>(parts: [&[f64]; 3]) -> (f64, f64) {
    let (mut mx, mut sq) = ([0.0f64; 4], [0.0f64; 4]);
    for part in parts {
        let chunks = part.chunks_exact(4);
        let rest = chunks.remainder();
        for c in chunks {
            for k in 0..4 {
                // Without `f64::max`'s branches.
                let a = c[k].abs();
                mx[k] = if a > mx[k] { a } else { mx[k] };
                if SQUARES {
                    sq[k] += c[k] * c[k];
                }
            }
        }
        for (k, v) in rest.iter().enumerate() {
            let a = v.abs();
            mx[k] = if a > mx[k] { a } else { mx[k] };
            if SQUARES {
                sq[k] += v * v;
            }
        }
    }
    let largest = mx[0].max(mx[1]).max(mx[2].max(mx[3]));
    (largest, (sq[0] + sq[1]) + (sq[2] + sq[3]))
}

#[cfg(test)]
mod tests {
    use super::largest_and_squares;

    #[test]
    fn the_lanes_give_the_plain_loops_maximum_and_sum_of_squares() {
        let mut seed = 7u64;
        let mut next = || (crate::test_random::uniform(&mut seed) - 0.5) * 1e3;
        for n in [0usize, 1, 3, 4, 5, 17, 64] {
            let parts: Vec<Vec<f64>> = (0..3).map(|k| (0..n + k).map(|_| next()).collect()).collect();
            let (mut mx, mut sq) = (0.0f64, 0.0f64);
            for v in parts.iter().flatten() {
                mx = mx.max(v.abs());
                sq += v * v;
            }
            let (lanes_mx, lanes_sq) = largest_and_squares::<true>([&parts[0], &parts[1], &parts[2]]);
            assert_eq!(lanes_mx, mx);
            assert_eq!(largest_and_squares::<false>([&parts[0], &parts[1], &parts[2]]), (mx, 0.0));
            assert!((lanes_sq - sq).abs() <= 1e-14 * sq, "{lanes_sq} against {sq}");
        }
        // A NaN is passed over by the maximum (as `f64::max`) and spoils the sum.
        let (mx, sq) = largest_and_squares::<true>([&[1.0, f64::NAN, -3.0], &[2.0], &[]]);
        assert_eq!(mx, 3.0);
        assert!(sq.is_nan());
    }
}
