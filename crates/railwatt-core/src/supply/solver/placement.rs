//! Placing a step's loads: which node each one is at (a fixed point's node, or a chain node
//! inside a span), the groups of loads sharing a node, the segment conductances between
//! chain nodes, the first guess of their potentials and of their groups' limits.

use super::super::leaky;
use super::super::network::{pot, FixedPoint, Ideal, Network, NONE};
use super::super::TrainLoad;
use super::laws::{lower_clamp, upper_clamp, Limit};
use super::workspace::{Elimination, Group, LoadMemo, Workspace, NO_GROUP};

impl Workspace {
    /// Inserts the loads: finds their spans or fixed points, sorts them along each span,
    /// groups coincident ones and sets the first guess of their node potentials and limits.
    pub(super) fn place(&mut self, net: &Network, loads: &[TrainLoad]) {
        let m = loads.len();
        if self.loads.len() != m {
            self.loads.resize(m, LoadMemo::default());
            self.load_point_after.resize(m, 0);
        }
        self.load_group.clear();
        self.load_group.resize(m, NO_GROUP);
        self.sort_by_node(net, loads);
        self.make_groups(net);
        self.size_chain();
        self.first_guess_in_spans(net);
        self.gather_earth_shunts(net);
        for g in 0..self.groups.len() {
            self.init_limits(net, g, loads);
        }
    }

    /// Fills `sort_buf` with (node key, offset, load) for every supplied load, sorted. The
    /// key of a load at a fixed point is `spans + its node` (points joined ideally are one
    /// node), of a load inside span s, `s`. The loads are listed in the last step's order
    /// first: they seldom change places, so the sort finds them in order.
    fn sort_by_node(&mut self, net: &Network, loads: &[TrainLoad]) {
        let m = loads.len();
        self.listed.clear();
        self.listed.resize(m, false);
        self.visit.clear();
        for &(_, _, i) in &self.sort_buf {
            if (i as usize) < m && !self.listed[i as usize] {
                self.listed[i as usize] = true;
                self.visit.push(i);
            }
        }
        self.visit.extend((0..m as u32).filter(|&i| !self.listed[i as usize]));
        self.sort_buf.clear();
        let nspan = net.spans.len() as u32;
        for &i in &self.visit {
            let t = &loads[i as usize];
            let k = t.at.conductor;
            if !net.supplied[k] {
                continue;
            }
            let pts = &net.points[net.points_of(k)];
            let x = t.at.offset_m.clamp(0.0, net.conductors[k].length_m);
            let j = point_after(pts, x, self.load_point_after[i as usize]);
            self.load_point_after[i as usize] = j as u32;
            let span = net.conductor_spans[k] + (j - 1).min(pts.len() - 2) as u32;
            // Within the merge distance of a fixed point, or on a span ideal on both sides:
            // at the fixed point's node.
            let merge_m = net.merge_m[k];
            let key = if x - pts[j - 1].offset_m <= merge_m || net.spans[span as usize].ideal == Ideal::Both {
                nspan + pts[j - 1].node
            } else if j < pts.len() && pts[j].offset_m - x <= merge_m {
                nspan + pts[j].node
            } else {
                span
            };
            self.sort_buf.push((key, x, i));
        }
        self.sort_buf.sort_unstable_by(|a, b| a.0.cmp(&b.0).then(a.1.total_cmp(&b.1)).then(a.2.cmp(&b.2)));
    }

    /// Makes the groups from the sorted loads: one per fixed-point node, one per cluster of
    /// loads within the merge distance of its first inside a span (chain nodes first, span
    /// by span).
    fn make_groups(&mut self, net: &Network) {
        let nspan = net.spans.len() as u32;
        self.order.clear();
        self.groups.clear();
        self.chain.x_m.clear();
        for sp in &mut self.spans {
            sp.count = 0;
        }
        let mut last_key = u32::MAX;
        let mut last_x = f64::NEG_INFINITY;
        self.n_chain = 0;
        for q in 0..self.sort_buf.len() {
            let (key, x, v) = self.sort_buf[q];
            let same = key == last_key
                && (key >= nspan || x - last_x <= net.merge_m[net.spans[key as usize].conductor as usize]);
            if !same {
                let g = self.groups.len() as u32;
                let fp = if key >= nspan { key - nspan } else { NONE };
                let at = self.order.len() as u32;
                self.groups.push(Group { first: at, end: at, fp, ..Default::default() });
                if key < nspan {
                    let sp = &mut self.spans[key as usize];
                    if sp.count == 0 {
                        sp.first = g;
                    }
                    sp.count += 1;
                    self.chain.x_m.push(x);
                    self.n_chain += 1;
                }
                last_key = key;
                last_x = x;
            }
            let g = self.groups.len() - 1;
            self.order.push(v);
            self.groups[g].end += 1;
            self.load_group[v as usize] = g as u32;
        }
    }

    /// Sizes the per-chain-node buffers (every entry is written before it is read).
    fn size_chain(&mut self) {
        let nn = self.n_chain;
        let c = &mut self.chain;
        for buf in [
            &mut c.zc,
            &mut c.zr,
            &mut c.zc_old,
            &mut c.zr_old,
            &mut c.fc,
            &mut c.fr,
            &mut c.dzc,
            &mut c.dzr,
            &mut c.gc,
            &mut c.gr,
            &mut c.hr,
        ] {
            buf.resize(nn, 0.0);
        }
        c.theta.resize(nn, Default::default());
        c.elim.resize(nn, Elimination::default());
    }

    /// Segment conductances and first-guess potentials of the chain nodes: the previous
    /// step's for a load that was solved, else linear between the span's ends. Sums every
    /// conductance of the step's system once into `floor_bound_s`: no node's rounding floor
    /// (`floor_s`) is larger.
    fn first_guess_in_spans(&mut self, net: &Network) {
        self.one_sided_chain = false;
        let mut sum_s = net.incident_sum_s;
        for (s, span) in net.spans.iter().enumerate() {
            let cnt = self.spans[s].count as usize;
            if cnt == 0 {
                continue;
            }
            self.one_sided_chain |= matches!(span.ideal, Ideal::Contact | Ideal::Return);
            let cond = &net.conductors[span.conductor as usize];
            let (rc, rr) = (cond.contact_ohm_per_m, cond.return_ohm_per_m);
            // An ideal side has no segments: its conductance is 0 and every chain node's
            // potential on it is its ends' one unknown.
            let g = |ideal: bool, ohm_per_m: f64, dx: f64| if ideal { 0.0 } else { 1.0 / (ohm_per_m * dx) };
            let (ic, ir) = (span.ideal.contact(), span.ideal.ret());
            // The return's segments as π's of a leaky line (1/(r·dx) and no shunt without
            // leakage); an ideal return's leakage is its span's, at its one unknown.
            let leak = if ir { 0.0 } else { net.return_earth_s_per_m[span.conductor as usize] };
            // γ once per span, not a square root per segment.
            let gamma = if leak == 0.0 { 0.0 } else { leaky::gamma(rr, leak) };
            let pi = |dx: f64| {
                let theta = leaky::Theta::of_gamma(gamma, dx);
                let (series, shunt) = leaky::pi_s(rr, leak, dx, theta);
                (if ir { 0.0 } else { series }, shunt, theta)
            };
            let a = span.a as usize;
            let (xa, xb) = (net.points[a].offset_m, net.points[a + 1].offset_m);
            let [ca, ra, cb, rb] = span.vars;
            let v = &self.fixed.v;
            let (pca, pra, pcb, prb) = (pot(v, ca), pot(v, ra), pot(v, cb), pot(v, rb));
            let first = self.spans[s].first as usize;
            let ch = &mut self.chain;
            let mut xprev = xa;
            for n in first..first + cnt {
                let x = ch.x_m[n];
                ch.gc[n] = g(ic, rc, x - xprev);
                (ch.gr[n], ch.hr[n], ch.theta[n]) = pi(x - xprev);
                sum_s += ch.gc[n] + ch.gr[n];
                xprev = x;
                let memo = self.loads[self.order[self.groups[n].first as usize] as usize];
                if self.warm && memo.warm {
                    ch.zc[n] = memo.contact_v;
                    ch.zr[n] = memo.return_v;
                } else {
                    let f = (x - xa) / (xb - xa);
                    ch.zc[n] = pca + f * (pcb - pca);
                    ch.zr[n] = pra + f * (prb - pra);
                }
                if ic {
                    ch.zc[n] = pca;
                }
                if ir {
                    ch.zr[n] = pra;
                }
            }
            self.spans[s].last_contact_s = g(ic, rc, xb - xprev);
            let last = &mut self.spans[s];
            (last.last_return_s, last.last_return_shunt_s, last.last_theta) = pi(xb - xprev);
            sum_s += last.last_contact_s + last.last_return_s;
        }
        // Above the rounding of any one node's sum of the same conductances.
        self.floor_bound_s = sum_s * (1.0 + 1e-9);
    }

    /// Group `g`'s clamp sets: the upper clamps with the lowest voltage and the holds with
    /// the highest; the previous step's state of a member is the first guess.
    fn init_limits(&mut self, net: &Network, g: usize, loads: &[TrainLoad]) {
        let (first, end) = (self.groups[g].first as usize, self.groups[g].end as usize);
        let mut cu = f64::INFINITY;
        let mut hu = f64::NEG_INFINITY;
        for q in first..end {
            let t = &loads[self.order[q] as usize];
            if let Some((u, _)) = upper_clamp(t) {
                cu = cu.min(u);
            }
            if let Some((u, _)) = lower_clamp(t) {
                hu = hu.max(u);
            }
        }
        if hu >= cu {
            // Conflicting limits at one node: the regeneration and absorption clamps win.
            hu = f64::NEG_INFINITY;
        }
        let grp = &mut self.groups[g];
        grp.clamp_v = cu;
        grp.hold_v = hu;
        grp.state = Limit::Free;
        grp.lambda = 0.0;
        if !self.warm {
            return;
        }
        for q in first..end {
            let v = self.order[q] as usize;
            let memo = self.loads[v];
            if !memo.warm {
                continue;
            }
            let st = memo.state;
            // The level it was at, if it is still one of the group's clamps.
            let level_ok = memo.level_v >= cu
                && (first..end)
                    .any(|q| upper_clamp(&loads[self.order[q] as usize]).is_some_and(|(u, _)| u == memo.level_v));
            let upper_ok = st.is_upper() && level_ok;
            let lower_ok =
                (st == Limit::Hold || st == Limit::Short) && lower_clamp(&loads[v]).is_some_and(|(u, _)| u == hu);
            if upper_ok || lower_ok {
                if upper_ok {
                    self.groups[g].clamp_v = memo.level_v;
                }
                self.groups[g].state = st;
                self.set_range(net, g, loads);
                let grp = &mut self.groups[g];
                grp.lambda = if st.is_constraint() { 0.0f64.clamp(grp.lam_lo, grp.lam_hi) } else { 0.0 };
                break;
            }
        }
    }
}

/// The first of a conductor's points beyond `x` (at least 1): `pts[j - 1] <= x < pts[j]`
/// inside the conductor. `hint`, the answer of the load's last step, is tried first (a
/// vehicle stays between the same points for many steps).
#[inline]
fn point_after(pts: &[FixedPoint], x: f64, hint: u32) -> usize {
    let h = hint as usize;
    if h >= 1 && h < pts.len() && pts[h - 1].offset_m <= x && x < pts[h].offset_m {
        return h;
    }
    pts.partition_point(|p| p.offset_m <= x).max(1)
}
