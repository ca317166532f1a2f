//! The chain of a span with one ideal side (a conductor given with no return resistance,
//! for one): the chain nodes' potentials on that side are the span's one unknown `q` of
//! it, so each node keeps one unknown, its potential `z` on the other side, and every
//! node's load couples it to `q`. The chain is eliminated node by node from end A as in
//! `assembly.rs`, with scalars: what a node leaves its successor is its coupling to end A's
//! potential `a` on the other side and to `q`. A node held at a voltage has no unknown left
//! (`z = q ± U`): its row and column join `q`'s, and its row gives the constraint current.

use super::super::ldl::LdlFactor;
use super::super::network::{add_at, pot, Ideal, Network};
use super::workspace::{Elimination, Workspace};
use super::Stop;

/// The condensed block of a span on (a, q, b) — `a` and `b` its ends' potentials on the
/// side that is not ideal — and its right-hand side.
#[derive(Default)]
struct Block {
    aa: f64,
    qq: f64,
    bb: f64,
    aq: f64,
    ab: f64,
    qb: f64,
    ra: f64,
    rq: f64,
    rb: f64,
}

/// The sides of a span with one ideal side, as slot indices of its 4×4 block and as
/// unknowns: (a, q, b), the pairs (a, q), (a, b), (q, b), and the sign `s` of U = s (z − q).
fn sides(net: &Network, s: usize) -> ([usize; 3], [usize; 3], [u32; 3], f64) {
    let span = &net.spans[s];
    let [ca, ra, cb, rb] = span.vars;
    if span.ideal == Ideal::Return {
        // Slots: diagonals 0..4 (cA, rA, cB, rB), pairs 4 (cA,rA) 5 (cA,cB) 7 (rA,cB).
        ([0, 1, 2], [4, 5, 7], [ca, ra, cb], 1.0)
    } else {
        // Pairs 4 (cA,rA) 8 (rA,rB) 6 (cA,rB).
        ([1, 0, 3], [4, 8, 6], [ra, ca, rb], -1.0)
    }
}

impl Workspace {
    /// Eliminates the chain of span `s` (one ideal side) and adds its condensed block.
    pub(super) fn eliminate_one_side(&mut self, net: &Network, factor: &mut LdlFactor, s: usize) -> Result<(), Stop> {
        let sp = self.spans[s];
        let (first, last) = (sp.first as usize, (sp.first + sp.count) as usize - 1);
        let (diag, pairs, _, sign) = sides(net, s);
        let ch = &mut self.chain;
        let ret_ideal = net.spans[s].ideal == Ideal::Return;
        let (go, g_last, fo) =
            if ret_ideal { (&ch.gc, sp.last_contact_s, &ch.fc) } else { (&ch.gr, sp.last_return_s, &ch.fr) };
        let mut k = Block { aa: go[first], bb: g_last, ..Default::default() };
        // What the nodes so far leave the next: its coupling to a and q, the correction of
        // its diagonal, and of its right-hand side.
        let (mut e_a, mut e_q, mut d_carry, mut r_carry) = (-go[first], 0.0, 0.0, 0.0);
        let mut negative = 0;
        for n in first..=last {
            let g_next = if n < last { go[n + 1] } else { g_last };
            let grp = &self.groups[n];
            let l = grp.conductance_s;
            // On a return that is not ideal, the leakage shunts of its two segments (none
            // on an ideal one).
            let h = self.chain_shunt_s[n];
            let d = go[n] + g_next + l - d_carry + h + self.shift_s;
            let eq = e_q - l;
            let r = -fo[n] + r_carry;
            k.qq += l;
            let mut el = Elimination { s: [d, 0.0, 0.0], c: [e_a, eq, 0.0, 0.0], ft: [r, 0.0], ..Default::default() };
            if grp.state.is_constraint() {
                // z = q + δ: the node's row and column join q's.
                let delta = sign * (grp.target_v - (ch.zc[n] - ch.zr[n]));
                k.qq += d + 2.0 * eq;
                k.aq += e_a;
                k.rq += r - (d + eq) * delta;
                k.ra -= e_a * delta;
                el.om[0] = delta;
                (e_a, e_q, d_carry, r_carry) = (0.0, -g_next, 0.0, g_next * delta);
            } else {
                if !(d.abs() > 1e-14 * (go[n] + g_next + l.abs())) {
                    return Err(Stop::Singular);
                }
                negative += (d < 0.0) as u32;
                k.aa -= e_a * e_a / d;
                k.aq -= e_a * eq / d;
                k.qq -= eq * eq / d;
                k.ra -= e_a * r / d;
                k.rq -= eq * r / d;
                (e_a, e_q, d_carry, r_carry) = (g_next * e_a / d, g_next * eq / d, g_next * g_next / d, g_next * r / d);
            }
            ch.elim[n] = el;
        }
        // The last carries are end B's.
        k.bb -= d_carry;
        k.ab += e_a;
        k.qb += e_q;
        k.rb += r_carry;
        self.chain_negative += negative;
        self.stamp_one_side(net, factor, s, &k, diag, pairs);
        Ok(())
    }

    /// Adds a condensed block on (a, q, b) to the fixed system.
    fn stamp_one_side(
        &mut self,
        net: &Network,
        factor: &mut LdlFactor,
        s: usize,
        k: &Block,
        diag: [usize; 3],
        pairs: [usize; 3],
    ) {
        let sl = &net.spans[s].slots;
        factor.add(sl[diag[0]], k.aa);
        factor.add(sl[diag[1]], k.qq);
        factor.add(sl[diag[2]], k.bb);
        factor.add(sl[pairs[0]], k.aq);
        factor.add(sl[pairs[1]], k.ab);
        factor.add(sl[pairs[2]], k.qb);
        let (_, _, vars, _) = sides(net, s);
        add_at(&mut self.fixed.dx, vars[0], k.ra);
        add_at(&mut self.fixed.dx, vars[1], k.rq);
        add_at(&mut self.fixed.dx, vars[2], k.rb);
    }

    /// The increments of span `s`'s chain nodes (one ideal side) from its ends', from end
    /// B back to end A, and the constraint currents' targets of held nodes.
    pub(super) fn back_substitute_one_side(&mut self, net: &Network, s: usize) {
        let sp = self.spans[s];
        let (first, last) = (sp.first as usize, (sp.first + sp.count) as usize - 1);
        let (_, _, vars, sign) = sides(net, s);
        let dx = &self.fixed.dx;
        let (za, zq, zb) = (pot(dx, vars[0]), pot(dx, vars[1]), pot(dx, vars[2]));
        let ret_ideal = net.spans[s].ideal == Ideal::Return;
        let mut next = zb;
        for n in (first..=last).rev() {
            let g_next = if n < last {
                if ret_ideal {
                    self.chain.gc[n + 1]
                } else {
                    self.chain.gr[n + 1]
                }
            } else if ret_ideal {
                sp.last_contact_s
            } else {
                sp.last_return_s
            };
            let el = self.chain.elim[n];
            let (d, e_a, eq, r) = (el.s[0], el.c[0], el.c[1], el.ft[0]);
            let grp = &mut self.groups[n];
            let z = if grp.state.is_constraint() {
                let z = zq + el.om[0];
                // The node's row: the constraint current's change.
                grp.lambda_new = grp.lambda + sign * (r - (d * z + e_a * za + eq * zq - g_next * next));
                z
            } else {
                (r - e_a * za - eq * zq + g_next * next) / d
            };
            if ret_ideal {
                self.chain.dzc[n] = z;
                self.chain.dzr[n] = zq;
            } else {
                self.chain.dzr[n] = z;
                self.chain.dzc[n] = zq;
            }
            next = z;
        }
    }
}
