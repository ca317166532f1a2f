//! One Newton step: J Δ = −F with the voltage constraints.
//!
//! The chain nodes inside each span are eliminated first (block-tridiagonal with 2×2 blocks,
//! O(loads)), which leaves a condensed 4×4 block on the span's end unknowns; the condensed
//! system on the fixed unknowns keeps its sparsity, so its symbolic factorisation (in the
//! network) serves every step. A constraint `U = target` at a chain node is eliminated
//! exactly (its two potentials collapse to one unknown with an offset); at a fixed point it
//! is an augmented stamp plus a bordered system solved through a small Schur complement.

use super::super::ldl::{LdlFactor, Slot};
use super::super::network::{add_at, pot, Ideal, Network};
use super::workspace::{Elimination, Group, Workspace};
use super::Stop;

/// Conductance of the augmentation used for a voltage constraint at a fixed point (S). Any
/// positive value gives the exact constraint; this one keeps the bordered system well scaled.
const ALPHA_S: f64 = 1e3;

/// Adds conductance `g` (S) between two unknowns: at their diagonal slots `da`, `db` and
/// their pair's slot.
#[inline]
fn stamp_conductance(factor: &mut LdlFactor, da: Slot, db: Slot, pair: Slot, g: f64) {
    factor.add(da, g);
    factor.add(db, g);
    factor.add(pair, -g);
}

/// Adds conductance `g` (S) between the contact and the return of fixed point `fp`.
#[inline]
fn stamp_point(net: &Network, factor: &mut LdlFactor, fp: usize, g: f64) {
    let p = &net.points[fp];
    stamp_conductance(factor, p.diag_c, p.diag_r, p.pair, g);
}

/// Adds `sign` times span `s`'s plain conductances (contact and return, no loads).
fn stamp_plain_span(net: &Network, factor: &mut LdlFactor, s: usize, sign: f64) {
    let span = &net.spans[s];
    let sl = &span.slots;
    stamp_conductance(factor, sl[0], sl[2], sl[5], sign * span.contact_s);
    stamp_conductance(factor, sl[1], sl[3], sl[8], sign * span.return_s);
}

/// A factor for `net` whose base holds what every step's Jacobian has: the links and every
/// span's plain conductances. An assembly then stamps only what changes.
pub(super) fn factor_with_base(net: &Network) -> LdlFactor {
    let mut factor = LdlFactor::new(&net.pattern);
    factor.clear();
    for b in &net.branches {
        stamp_conductance(&mut factor, b.da, b.db, b.pair, b.conductance_s);
    }
    for s in 0..net.spans.len() {
        stamp_plain_span(net, &mut factor, s, 1.0);
    }
    factor.keep_as_base();
    factor
}

impl Workspace {
    /// Assembles and solves the Newton system; the increments go to `fixed.dx`,
    /// `chain.dzc`/`dzr` and the groups' `lambda_new`.
    /// Also tells whether the reduced Jacobian (the constraints eliminated) is positive
    /// definite, `self.stable`, from the signs of the pivots.
    pub(super) fn newton_step(&mut self, net: &Network, factor: &mut LdlFactor) -> Result<(), Stop> {
        factor.clear();
        self.chain_negative = 0;
        self.assemble_fixed(net, factor);
        if self.shift_s > 0.0 {
            for i in 0..net.pattern.len() {
                factor.add(net.pattern.slot(i as u32, i as u32), self.shift_s);
            }
        }
        if net.earthed {
            self.stamp_earth(net, factor);
        }
        // A span without loads is in the base as it is; one with a chain trades its plain
        // conductances for the chain's condensed block.
        for s in 0..net.spans.len() {
            if self.spans[s].count == 0 {
                continue;
            }
            stamp_plain_span(net, factor, s, -1.0);
            if matches!(net.spans[s].ideal, Ideal::Contact | Ideal::Return) {
                self.eliminate_one_side(net, factor, s)?;
            } else {
                self.eliminate_chain(net, factor, s)?;
            }
        }
        if !factor.factor(&net.pattern) {
            return Err(Stop::Singular);
        }
        factor.solve(&net.pattern, &mut self.fixed.dx);
        let negative = factor.negative_pivots();
        let mut stable = self.chain_negative == 0;
        if !self.border.groups.is_empty() {
            let schur_negative = self.bordered(net, factor, negative > 0)?;
            // Inertia of the bordered system: the Jacobian on the constraints' null space
            // has neg(J + αBBᵀ) − neg(BᵀZ) negative eigenvalues.
            stable &= negative == schur_negative.unwrap_or(0);
        } else {
            stable &= negative == 0;
        }
        self.stable = stable;
        self.keep_for_chord();
        for s in 0..net.spans.len() {
            if self.spans[s].count == 0 {
                continue;
            }
            if matches!(net.spans[s].ideal, Ideal::Contact | Ideal::Return) {
                self.back_substitute_one_side(net, s);
            } else {
                self.back_substitute(net, s);
            }
        }
        Ok(())
    }

    /// Whether the factorisation just made can serve chord steps, and the branches of the
    /// substations and devices it was made on.
    fn keep_for_chord(&mut self) {
        let constrained = self.groups.iter().any(|g| g.state.is_constraint());
        self.chord_allowed = !self.one_sided_chain && !constrained && self.shift_s == 0.0;
        let feeds = self.feeds.iter().chain(&self.devices).map(|f| f.conductance_s);
        self.factored_feed_s.clear();
        self.factored_feed_s.extend(feeds);
    }

    /// Whether every substation and device is on the branch of its law (the same
    /// conductance) it was factored on.
    pub(super) fn branches_as_factored(&self) -> bool {
        let now = self.feeds.iter().chain(&self.devices).map(|f| f.conductance_s);
        self.factored_feed_s.iter().zip(now).all(|(&was, is)| was == is)
    }

    /// A chord step: J Δ = −F on the Jacobian of the last Newton step, through its factor
    /// and its chains' eliminations (only the right-hand sides are swept again). For where
    /// that Jacobian still holds (`chord_allowed`, the same active set and branches): the
    /// loads' conductances have moved by a fraction of the last step, so the step converges
    /// at that fraction's rate at the cost of a solve, without an assembly or a
    /// factorisation.
    pub(super) fn chord_step(&mut self, net: &Network, factor: &LdlFactor) {
        debug_assert!(self.chord_allowed);
        for (d, f) in self.fixed.dx.iter_mut().zip(&self.fixed.f) {
            *d = -f;
        }
        for s in 0..net.spans.len() {
            if self.spans[s].count > 0 {
                self.chain_right_hand_side(net, s);
            }
        }
        factor.solve(&net.pattern, &mut self.fixed.dx);
        for s in 0..net.spans.len() {
            if self.spans[s].count > 0 {
                self.back_substitute(net, s);
            }
        }
    }

    /// The right-hand-side half of `eliminate_chain` on its stored eliminations: each
    /// node's ω for the present mismatch, and what the chain adds to its ends' right-hand
    /// sides.
    fn chain_right_hand_side(&mut self, net: &Network, s: usize) {
        let sp = self.spans[s];
        let first = sp.first as usize;
        let last = first + sp.count as usize - 1;
        let ch = &mut self.chain;
        let mut rhs = ChainRhs::default();
        for n in first..=last {
            let (gcr, grr) = ch.segment_after(&sp, n);
            let e = &mut ch.elim[n];
            e.ft = rhs.node_rhs(ch.fc[n], ch.fr[n]);
            e.om = inverse_times(e.w, e.ft);
            rhs.absorb(&e.c, e.om, gcr, grr);
        }
        rhs.add_to(&net.spans[s].vars, &mut self.fixed.dx);
    }

    /// The right-hand side −F and the stamps of substations and the groups at fixed points
    /// (with the augmentation of their constraints); the links are in the base.
    fn assemble_fixed(&mut self, net: &Network, factor: &mut LdlFactor) {
        for (d, f) in self.fixed.dx.iter_mut().zip(&self.fixed.f) {
            *d = -f;
        }
        for s in 0..net.substations.len() {
            if net.feeds[s].active {
                stamp_point(net, factor, net.feeds[s].point as usize, self.feeds[s].conductance_s);
            }
        }
        self.border.groups.clear();
        for g in self.n_chain..self.groups.len() {
            let grp = &self.groups[g];
            let fp = grp.fp as usize;
            stamp_point(net, factor, fp, grp.conductance_s);
            if grp.state.is_constraint() {
                // Augmented constraint: α B (BᵀΔ − d) added to the equations.
                let d = grp.target_v - self.group_voltage(net, g);
                stamp_point(net, factor, fp, ALPHA_S);
                let p = &net.points[fp];
                add_at(&mut self.fixed.dx, p.contact, ALPHA_S * d);
                add_at(&mut self.fixed.dx, p.ret, -ALPHA_S * d);
                self.border.groups.push(g as u32);
            }
        }
    }

    /// The Jacobian of the currents into earth: the leakage shunts at span ends as the
    /// placement gathered them per unknown for the residual (`gather_earth_shunts`; a
    /// chain's nodes take theirs in its elimination) and the devices.
    fn stamp_earth(&self, net: &Network, factor: &mut LdlFactor) {
        for (&slot, &g) in self.earth_slots.iter().zip(&self.earth_shunt_s) {
            factor.add(slot, g);
        }
        for (d, dev) in net.devices.iter().enumerate() {
            if dev.active {
                factor.add(net.points[dev.point as usize].diag_r, self.devices[d].conductance_s);
            }
        }
    }

    /// Voltage constraints at fixed points: Δ = y0 − Zλ with (BᵀZ)λ = Bᵀy0 − d. With
    /// `inertia`, also returns the number of negative eigenvalues of BᵀZ.
    fn bordered(&mut self, net: &Network, factor: &LdlFactor, inertia: bool) -> Result<Option<u32>, Stop> {
        let n = net.pattern.len();
        let m = self.border.groups.len();
        let bd = &mut self.border;
        bd.z.resize(n * m, 0.0);
        bd.schur.resize(m * m, 0.0);
        bd.rhs.resize(m, 0.0);
        for j in 0..m {
            let p = &net.points[self.groups[bd.groups[j] as usize].fp as usize];
            let col = &mut bd.z[j * n..(j + 1) * n];
            col.fill(0.0);
            add_at(col, p.contact, 1.0);
            add_at(col, p.ret, -1.0);
            factor.solve(&net.pattern, col);
        }
        for i in 0..m {
            let g = bd.groups[i] as usize;
            let fp = self.groups[g].fp as usize;
            for j in 0..m {
                bd.schur[i * m + j] = net.point_voltage(&bd.z[j * n..(j + 1) * n], fp);
            }
            let d = self.groups[g].target_v - net.point_voltage(&self.fixed.v, fp);
            bd.rhs[i] = net.point_voltage(&self.fixed.dx, fp) - d;
        }
        let negative = if inertia {
            bd.scratch.clone_from(&bd.schur);
            Some(symmetric_negatives(&mut bd.scratch, m).ok_or(Stop::Singular)?)
        } else {
            None
        };
        if !dense_solve(&mut bd.schur, &mut bd.rhs, m) {
            return Err(Stop::Singular);
        }
        for j in 0..m {
            // The right-hand side already holds the present constraint current: this is its change.
            let lam = bd.rhs[j];
            let grp = &mut self.groups[bd.groups[j] as usize];
            grp.lambda_new = grp.lambda + lam;
            for (d, z) in self.fixed.dx.iter_mut().zip(&bd.z[j * n..(j + 1) * n]) {
                *d -= z * lam;
            }
        }
        Ok(negative)
    }

    /// Eliminates the chain nodes of span `s`, node by node from end A, and adds the
    /// condensed 4×4 block and right-hand side to the fixed system.
    fn eliminate_chain(&mut self, net: &Network, factor: &mut LdlFactor, s: usize) -> Result<(), Stop> {
        let sp = self.spans[s];
        let first = sp.first as usize;
        let last = first + sp.count as usize - 1;
        let ch = &mut self.chain;
        let mut sweep = Sweep::new(ch.gc[first], ch.gr[first]);
        for n in first..=last {
            // Conductances of the segment to the next node (or to end B).
            let (gcr, grr) = ch.segment_after(&sp, n);
            let grp = &self.groups[n];
            let l = grp.conductance_s;
            let c = &sweep.carry;
            let shift = self.shift_s;
            // The leakage shunts of its two return segments.
            let hr = self.chain_shunt_s[n];
            let sm = [ch.gc[n] + gcr + l - c[0] + shift, -l - c[1], ch.gr[n] + grr + l - c[2] + hr + shift];
            self.chain_negative += block_negatives(grp, sm);
            let ft = sweep.rhs.node_rhs(ch.fc[n], ch.fr[n]);
            let (w, om) = node_inverse(grp, sm, ft, ch.zc[n] - ch.zr[n])?;
            ch.elim[n] = Elimination { s: sm, c: sweep.cmat, ft, w, om };
            sweep.absorb(w, om, gcr, grr);
        }
        sweep.stamp(net, factor, s, &mut self.fixed.dx, sp.last_contact_s, sp.last_return_s);
        Ok(())
    }

    /// Recovers the increments of span `s`'s chain nodes from its ends' increments, from
    /// end B back to end A, and the constraint currents' targets of constrained nodes.
    fn back_substitute(&mut self, net: &Network, s: usize) {
        let sp = self.spans[s];
        let first = sp.first as usize;
        let [ca, ra, cb, rb] = net.spans[s].vars;
        let dx = &self.fixed.dx;
        let za = [pot(dx, ca), pot(dx, ra)];
        let mut next = [pot(dx, cb), pot(dx, rb)];
        let mut gr = [sp.last_contact_s, sp.last_return_s];
        let ch = &mut self.chain;
        for n in (first..first + sp.count as usize).rev() {
            let cw = &ch.elim[n];
            let v = [
                cw.c[0] * za[0] + cw.c[1] * za[1] + gr[0] * next[0],
                cw.c[2] * za[0] + cw.c[3] * za[1] + gr[1] * next[1],
            ];
            let z = [cw.om[0] + cw.w[0] * v[0] + cw.w[1] * v[1], cw.om[1] + cw.w[1] * v[0] + cw.w[2] * v[1]];
            let g = &mut self.groups[n];
            if g.state.is_constraint() {
                // The right-hand side holds the present constraint current: this is its change.
                g.lambda_new = g.lambda + cw.ft[0] - (cw.s[0] * z[0] + cw.s[1] * z[1]) + v[0];
            }
            ch.dzc[n] = z[0];
            ch.dzr[n] = z[1];
            next = z;
            gr = [ch.gc[n], ch.gr[n]];
        }
    }
}

/// W = S⁻¹ (symmetric, [a, b, d]) and ω = W f̃ for a chain node with block `sm` and
/// right-hand side `ft`. A node in a voltage constraint (at voltage `u` now) has one unknown
/// left, its return potential, with the contact at return + target: W is 1/σ throughout.
#[inline]
fn node_inverse(grp: &Group, sm: [f64; 3], ft: [f64; 2], u: f64) -> Result<([f64; 3], [f64; 2]), Stop> {
    if grp.state.is_constraint() {
        let sigma = sm[0] + 2.0 * sm[1] + sm[2];
        if !(sigma.abs() > 1e-14 * (sm[0].abs() + sm[2].abs())) {
            return Err(Stop::Singular);
        }
        let d = grp.target_v - u;
        let rho = (ft[0] - d * sm[0] + ft[1] - d * sm[1]) / sigma;
        let is = 1.0 / sigma;
        Ok(([is, is, is], [rho + d, rho]))
    } else {
        let det = sm[0] * sm[2] - sm[1] * sm[1];
        if !(det.abs() > 1e-14 * (sm[0] * sm[2]).abs()) {
            return Err(Stop::Singular);
        }
        let id = 1.0 / det;
        let w = [sm[2] * id, -sm[1] * id, sm[0] * id];
        Ok((w, inverse_times(w, ft)))
    }
}

/// ω = W f̃ for a symmetric 2×2 `w` ([a, b, d]).
#[inline]
fn inverse_times(w: [f64; 3], ft: [f64; 2]) -> [f64; 2] {
    [w[0] * ft[0] + w[1] * ft[1], w[1] * ft[0] + w[2] * ft[1]]
}

/// Negative eigenvalues of a chain node's block `sm` (reduced to one unknown when the node
/// is in a voltage constraint): its contribution to the Jacobian's inertia.
#[inline]
fn block_negatives(grp: &Group, sm: [f64; 3]) -> u32 {
    if grp.state.is_constraint() {
        return (sm[0] + 2.0 * sm[1] + sm[2] < 0.0) as u32;
    }
    let det = sm[0] * sm[2] - sm[1] * sm[1];
    if det < 0.0 {
        1
    } else if sm[0] < 0.0 {
        2
    } else {
        0
    }
}

/// Negative pivots of a small symmetric matrix (row-major, overwritten) by LDLᵀ without
/// pivoting; `None` when a pivot vanishes.
fn symmetric_negatives(a: &mut [f64], n: usize) -> Option<u32> {
    let mut negative = 0;
    for k in 0..n {
        let d = a[k * n + k];
        let scale = (0..n).map(|j| a[k * n + j].abs()).fold(0.0, f64::max);
        if !(d.abs() > 1e-13 * scale) {
            return None;
        }
        negative += (d < 0.0) as u32;
        for i in k + 1..n {
            let f = a[i * n + k] / d;
            for j in k..n {
                a[i * n + j] -= f * a[k * n + j];
            }
        }
    }
    Some(negative)
}

/// What the elimination of a span's chain carries from node to node.
struct Sweep {
    /// End A's block (symmetric [a, b, d]) after the nodes so far.
    ea: [f64; 3],
    /// The next node's block correction from the nodes so far.
    carry: [f64; 3],
    /// The right-hand sides.
    rhs: ChainRhs,
    /// The next node's coupling to end A (row-major 2×2).
    cmat: [f64; 4],
}

impl Sweep {
    /// Before the first node, joined to end A by conductances `gc`, `gr` (S).
    fn new(gc: f64, gr: f64) -> Sweep {
        Sweep { ea: [gc, 0.0, gr], carry: [0.0; 3], rhs: ChainRhs::default(), cmat: [gc, 0.0, 0.0, gr] }
    }

    /// Eliminates a node with inverse `w` and increment `om`, joined to the next node by
    /// `gcr`, `grr` (S): ea −= Cᵀ W C, rhs_a += Cᵀ ω, and the carries for the next node.
    #[inline]
    fn absorb(&mut self, w: [f64; 3], om: [f64; 2], gcr: f64, grr: f64) {
        let cmat = self.cmat;
        // W C (2×2).
        let wc = [
            w[0] * cmat[0] + w[1] * cmat[2],
            w[0] * cmat[1] + w[1] * cmat[3],
            w[1] * cmat[0] + w[2] * cmat[2],
            w[1] * cmat[1] + w[2] * cmat[3],
        ];
        self.ea[0] -= cmat[0] * wc[0] + cmat[2] * wc[2];
        self.ea[1] -= cmat[0] * wc[1] + cmat[2] * wc[3];
        self.ea[2] -= cmat[1] * wc[1] + cmat[3] * wc[3];
        self.rhs.absorb(&cmat, om, gcr, grr);
        self.carry = [gcr * gcr * w[0], gcr * grr * w[1], grr * grr * w[2]];
        self.cmat = [gcr * wc[0], gcr * wc[1], grr * wc[2], grr * wc[3]];
    }

    /// Adds the condensed block on (cA, rA, cB, rB), [[ea, −Cᵀ], [−C, G − GWG]] with
    /// C = G W C_m, and its right-hand side; `gc_last`, `gr_last` join the last node to end B.
    fn stamp(&self, net: &Network, factor: &mut LdlFactor, s: usize, dx: &mut [f64], gc_last: f64, gr_last: f64) {
        let (ea, cmat, carry) = (&self.ea, &self.cmat, &self.carry);
        let kbb = [gc_last - carry[0], -carry[1], gr_last - carry[2]];
        let span = &net.spans[s];
        let sl = &span.slots;
        factor.add(sl[0], ea[0]);
        factor.add(sl[1], ea[2]);
        factor.add(sl[2], kbb[0]);
        factor.add(sl[3], kbb[2]);
        factor.add(sl[4], ea[1]); // (cA, rA)
        factor.add(sl[5], -cmat[0]); // (cA, cB)
        factor.add(sl[6], -cmat[2]); // (cA, rB)
        factor.add(sl[7], -cmat[1]); // (rA, cB)
        factor.add(sl[8], -cmat[3]); // (rA, rB)
        factor.add(sl[9], kbb[1]); // (cB, rB)
        self.rhs.add_to(&span.vars, dx);
    }
}

/// The right-hand sides a chain's elimination carries from node to node: end A's after
/// the nodes so far, and the next node's correction. One for the Newton step's elimination
/// (`Sweep`) and the chord step's sweep of its stored eliminations.
#[derive(Default)]
struct ChainRhs {
    rhs_a: [f64; 2],
    carry_f: [f64; 2],
}

impl ChainRhs {
    /// A node's right-hand side f̃ from its mismatch (contact, return) and the carry.
    #[inline]
    fn node_rhs(&self, fc: f64, fr: f64) -> [f64; 2] {
        [-fc + self.carry_f[0], -fr + self.carry_f[1]]
    }

    /// A node eliminated with increment `om`, coupled to end A by `c` (row-major 2×2) and
    /// joined to the next node by `gcr`, `grr` (S): rhs_a += Cᵀ ω, and the next carry.
    #[inline]
    fn absorb(&mut self, c: &[f64; 4], om: [f64; 2], gcr: f64, grr: f64) {
        self.rhs_a[0] += c[0] * om[0] + c[2] * om[1];
        self.rhs_a[1] += c[1] * om[0] + c[3] * om[1];
        self.carry_f = [gcr * om[0], grr * om[1]];
    }

    /// Adds them to the span's ends (`vars`: cA, rA, cB, rB) in `dx`.
    fn add_to(&self, vars: &[u32; 4], dx: &mut [f64]) {
        let [ca, ra, cb, rb] = *vars;
        add_at(dx, ca, self.rhs_a[0]);
        add_at(dx, ra, self.rhs_a[1]);
        add_at(dx, cb, self.carry_f[0]);
        add_at(dx, rb, self.carry_f[1]);
    }
}

/// Gaussian elimination with partial pivoting on a small dense system (row-major, in place).
fn dense_solve(a: &mut [f64], b: &mut [f64], n: usize) -> bool {
    for k in 0..n {
        let mut p = k;
        for i in k + 1..n {
            if a[i * n + k].abs() > a[p * n + k].abs() {
                p = i;
            }
        }
        if !(a[p * n + k].abs() > 0.0) {
            return false;
        }
        if p != k {
            for j in 0..n {
                a.swap(k * n + j, p * n + j);
            }
            b.swap(k, p);
        }
        for i in k + 1..n {
            let f = a[i * n + k] / a[k * n + k];
            for j in k..n {
                a[i * n + j] -= f * a[k * n + j];
            }
            b[i] -= f * b[k];
        }
    }
    for k in (0..n).rev() {
        let mut s = b[k];
        for j in k + 1..n {
            s -= a[k * n + j] * b[j];
        }
        b[k] = s / a[k * n + k];
    }
    true
}

#[cfg(test)]
mod tests {
    use super::super::super::{Conductor, Network, Position, Substation, TrainLoad};
    use super::super::workspace::Workspace;

    #[test]
    fn a_chord_step_on_the_jacobian_it_was_factored_at_is_the_newton_step() {
        // Two spans between three substations, with chains of two and of three vehicles
        // (drawing and regenerating; the second span's ends both unknowns, the first's
        // return at end A the reference): the chord step's right-hand-side sweeps, from
        // the stored eliminations, must give the increments of the Newton step they came
        // from.
        let line = Conductor { length_m: 6000.0, contact_ohm_per_m: 0.131e-3, return_ohm_per_m: 0.018e-3 };
        let feed = |x: f64| Substation::diode(Position::new(0, x), 790.0, 0.033);
        let net = Network::new(&[line], &[], &[feed(0.0), feed(3000.0), feed(6000.0)]).unwrap();
        let at = |x: f64, p: f64| TrainLoad::new(Position::new(0, x), p);
        let loads = [at(700.0, 1.2e6), at(2100.0, -0.6e6), at(3600.0, 0.8e6), at(4400.0, 1.5e6), at(5300.0, -0.5e6)];
        let (mut work, mut factor) = (Workspace::new(&net), super::factor_with_base(&net));
        work.start_cold(&net, &loads);
        work.mu = 1.0;
        work.evaluate(&net, &loads);
        work.residual(&net);
        work.newton_step(&net, &mut factor).unwrap();
        assert!(work.chord_allowed && work.n_chain == 5);
        let newton = [work.fixed.dx.clone(), work.chain.dzc.clone(), work.chain.dzr.clone()];
        work.chord_step(&net, &factor);
        let chord = [&work.fixed.dx, &work.chain.dzc, &work.chain.dzr];
        let scale = newton.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
        assert!(scale > 1.0, "the step moves the potentials: {scale} V");
        for (a, b) in newton.iter().flatten().zip(chord.into_iter().flatten()) {
            assert!((a - b).abs() <= 1e-12 * scale, "{a} V against {b} V");
        }
    }
}
