//! What flows through the earth in the solved state: the leakage of the returns along
//! every span and chain segment (from the exact profile of a leaky line, `leaky.rs`), the
//! substations' earthing and the voltage limiters; the rail potentials of the results.

use super::super::leaky;
use super::super::network::{add_at, pot, DeviceOwner, Network, NONE};
use super::super::Solution;
use super::laws::{device_current, device_energy};
use super::workspace::{SpanReturn, Workspace};

/// Sums over the returns' leakage.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Leakage {
    /// Power the π shunts take (W): Σ shunt·v² at the π ends. With the series part it is
    /// all the returns take; it is not the split between series and leakage losses.
    pub(super) shunt_w: f64,
    /// The loss in the leakage itself, ∫ g v² dx (W).
    pub(super) loss_w: f64,
    /// ∫ g max(v, 0) dx (A): the current leaving the rails for earth.
    pub(super) stray_a: f64,
}

impl SpanReturn {
    /// Span `s`'s return without vehicles: its θ as [`Workspace::span_stretches`] takes it,
    /// its leakage as [`Workspace::leakage`] (an ideal return's lumped, of no resistance).
    pub(super) fn of(net: &Network, s: usize) -> SpanReturn {
        let span = &net.spans[s];
        let (k, a) = (span.conductor as usize, span.a as usize);
        let len = net.points[a + 1].offset_m - net.points[a].offset_m;
        let (r, g) = span_return(net, s);
        let r_leak = if span.ideal.ret() { 0.0 } else { net.conductors[k].return_ohm_per_m };
        let g_leak = net.return_earth_s_per_m[k];
        SpanReturn {
            theta: leaky::Theta::of(r, g, len),
            leak: leaky::StretchLeak::new(r_leak, g_leak, len, leaky::Theta::of(r_leak, g_leak, len)),
        }
    }
}

impl Workspace {
    /// The returns' leakage at the present potentials; per conductor, its stray current
    /// added into `per_conductor`. Stretch by stretch (a span without vehicles, or a segment
    /// of a chain; an ideal return's span as one stretch), a span's chain read as slices.
    pub(super) fn leakage(&self, net: &Network, per_conductor: &mut [f64]) -> Leakage {
        let (v, ch) = (&self.fixed.v, &self.chain);
        let mut sum = Leakage::default();
        let mut add = |out: &mut f64, (shunt, stray, loss): (f64, f64, f64), v0: f64, v1: f64| {
            sum.shunt_w += shunt * (v0 * v0 + v1 * v1);
            sum.loss_w += loss;
            sum.stray_a += stray;
            *out += stray;
        };
        for ((span, sp), ret) in net.spans.iter().zip(&self.spans).zip(&self.span_returns) {
            let k = span.conductor as usize;
            let g = net.return_earth_s_per_m[k];
            if g == 0.0 {
                continue;
            }
            let out = &mut per_conductor[k];
            let [_, ra, _, rb] = span.vars;
            let (va, vb) = (pot(v, ra), pot(v, rb));
            if sp.count == 0 || span.ideal.ret() {
                add(out, ret.leak.at(va, vb), va, vb);
                continue;
            }
            let (first, end) = (sp.first as usize, (sp.first + sp.count) as usize);
            let (mut x0, mut r0) = (net.points[span.a as usize].offset_m, va);
            let chain =
                ch.x_m[first..end].iter().zip(&ch.zr[first..end]).zip(&ch.theta[first..end]).zip(&ch.hr[first..end]);
            for (((&x, &z), &theta), &shunt_s) in chain {
                let (stray, loss) = leaky::segment_leakage(g * (x - x0), theta, shunt_s, r0, z);
                add(out, (shunt_s, stray, loss), r0, z);
                (x0, r0) = (x, z);
            }
            let big_g = g * (net.points[span.a as usize + 1].offset_m - x0);
            let (stray, loss) = leaky::segment_leakage(big_g, sp.last_theta, sp.last_return_shunt_s, r0, vb);
            add(out, (sp.last_return_shunt_s, stray, loss), r0, vb);
        }
        sum
    }

    /// The co-content of the earth paths (W): half the shunts' power and the devices'.
    pub(super) fn earth_energy(&self, net: &Network) -> f64 {
        if !net.earthed {
            return 0.0;
        }
        // Only the shunts' power, as the placement gathered them for the residual (whose
        // term this is the gradient of): not the leakage's integrals (stray current, loss).
        let (v, zr) = (&self.fixed.v, &self.chain.zr);
        let mut shunt_w = 0.0;
        for (&i, &g) in self.earth_unknowns.iter().zip(&self.earth_shunt_s) {
            let p = pot(v, i);
            shunt_w += g * p * p;
        }
        for (z, g) in zr.iter().zip(&self.chain_shunt_s) {
            shunt_w += g * z * z;
        }
        let mut e = 0.5 * shunt_w;
        for dev in net.devices.iter().filter(|d| d.active) {
            e += device_energy(dev.law, pot(&self.fixed.v, net.points[dev.point as usize].ret));
        }
        e
    }

    /// The earth's part of the solution: the losses through it, the stray current, the
    /// substations' rail potentials and earthing currents and the limiters' states. The
    /// series losses of a leaky return are what its π takes less the leakage's own loss.
    pub(super) fn fill_earth(&self, net: &Network, sol: &mut Solution) {
        let v = &self.fixed.v;
        for (s, r) in sol.substations.iter_mut().enumerate() {
            r.rail_potential_v = pot(v, net.points[net.feeds[s].point as usize].ret);
            r.earthing_current_a = 0.0;
        }
        sol.conductor_stray_a.clear();
        sol.conductor_stray_a.resize(net.conductors.len(), 0.0);
        sol.limiters.clear();
        sol.limiters.resize(net.earth.limiters.len(), Default::default());
        sol.earth_loss_w = 0.0;
        sol.stray_current_a = 0.0;
        if !net.earthed {
            return;
        }
        let leak = self.leakage(net, &mut sol.conductor_stray_a);
        sol.conductor_loss_w += leak.shunt_w - leak.loss_w;
        sol.earth_loss_w = leak.loss_w;
        sol.stray_current_a = leak.stray_a;
        for dev in &net.devices {
            let u = pot(v, net.points[dev.point as usize].ret);
            let i = if dev.active { device_current(dev.law, u).0 } else { 0.0 };
            // Its loss: the current through its resistance (the threshold is a junction's
            // drop, also lost).
            sol.earth_loss_w += u * i;
            match dev.owner {
                DeviceOwner::Substation(s) => sol.substations[s as usize].earthing_current_a = i,
                DeviceOwner::Limiter(l) => {
                    sol.limiters[l as usize] = super::super::LimiterResult { rail_potential_v: u, current_a: i }
                }
            }
        }
    }
}

impl Workspace {
    /// The return's profile along span `s`, stretch by stretch between its nodes in order,
    /// into `out` (cleared first); one stretch at 0 V before any solve.
    pub(super) fn span_stretches(&self, net: &Network, s: usize, out: &mut Vec<leaky::RailStretch>) {
        out.clear();
        let span = &net.spans[s];
        let a = span.a as usize;
        let (xa, xb) = (net.points[a].offset_m, net.points[a + 1].offset_m);
        if !self.warm {
            return out.push(leaky::RailStretch::with_theta((xa, 0.0), (xb, 0.0), 0.0, 0.0, Default::default()));
        }
        let (v, ch) = (&self.fixed.v, &self.chain);
        let [_, ra, _, rb] = span.vars;
        let (r, g) = span_return(net, s);
        let sp = self.spans[s];
        if sp.count == 0 {
            let theta = self.span_returns[s].theta;
            return out.push(leaky::RailStretch::with_theta((xa, pot(v, ra)), (xb, pot(v, rb)), r, g, theta));
        }
        let mut start = (xa, pot(v, ra));
        for n in sp.first as usize..(sp.first + sp.count) as usize {
            let end = (ch.x_m[n], ch.zr[n]);
            out.push(leaky::RailStretch::with_theta(start, end, r, g, ch.theta[n]));
            start = end;
        }
        out.push(leaky::RailStretch::with_theta(start, (xb, pot(v, rb)), r, g, sp.last_theta));
    }
}

impl Workspace {
    /// This step's leakage shunts after the placement: at the fixed points summed per
    /// unknown, and per chain node (zeros without leakage), so that the residual and the
    /// eliminations take them in one pass.
    pub(super) fn gather_earth_shunts(&mut self, net: &Network) {
        self.chain_shunt_s.clear();
        self.chain_shunt_s.resize(self.n_chain, 0.0);
        if !net.earthed {
            return;
        }
        let (sums, ch, chain_sums) = (&mut self.earth_shunt_s, &self.chain, &mut self.chain_shunt_s);
        sums.fill(0.0);
        for ((span, sp), &[ea, eb]) in net.spans.iter().zip(&self.spans).zip(&self.span_earth_ends) {
            if ea == NONE && eb == NONE {
                continue;
            }
            if sp.count == 0 || span.ideal.ret() {
                add_at(sums, ea, span.return_shunt_s);
                add_at(sums, eb, span.return_shunt_s);
                continue;
            }
            let chain = sp.first as usize..(sp.first + sp.count) as usize;
            let (hr, out) = (&ch.hr[chain.clone()], &mut chain_sums[chain]);
            add_at(sums, ea, hr[0]);
            // A chain node's two segments: its own and the next one (the last's, to end B).
            for (o, w) in out.iter_mut().zip(hr.windows(2)) {
                *o = w[0] + w[1];
            }
            let last = hr.len() - 1;
            out[last] = hr[last] + sp.last_return_shunt_s;
            add_at(sums, eb, sp.last_return_shunt_s);
        }
    }

    /// The spans with a node of their return (an end or a vehicle) outside `within[s]` (V),
    /// ascending, into `out` (cleared first); every node is at 0 V before any solve.
    pub(super) fn spans_outside(&self, net: &Network, within: &[(f64, f64)], out: &mut Vec<u32>) {
        // Every span written, the next one over it unless it is outside, and every node
        // compared: no branch on the outcomes, which are hard to predict (more instructions,
        // less time).
        out.clear();
        out.resize(net.spans.len(), 0);
        let mut listed = 0;
        let (v, zr) = (&self.fixed.v, &self.chain.zr);
        for (s, ((span, sp), &(lo, hi))) in net.spans.iter().zip(&self.spans).zip(within).enumerate() {
            // NaN counts as outside.
            let inside = |x: f64| (x >= lo) & (x <= hi);
            let [_, ra, _, rb] = span.vars;
            let quiet = if !self.warm {
                inside(0.0)
            } else {
                let chain = if sp.count > 0 { &zr[sp.first as usize..(sp.first + sp.count) as usize] } else { &[] };
                chain.iter().fold(inside(pot(v, ra)) & inside(pot(v, rb)), |q, &z| q & inside(z))
            };
            out[listed] = s as u32;
            listed += usize::from(!quiet);
        }
        out.truncate(listed);
    }

    /// Span `s`'s return nodes in order (its ends and the vehicles on it) as (m from the
    /// conductor's start, V), into `out` (cleared first); at 0 V before any solve.
    pub(super) fn span_nodes(&self, net: &Network, s: usize, out: &mut Vec<(f64, f64)>) {
        out.clear();
        let (span, sp) = (&net.spans[s], self.spans[s]);
        let a = span.a as usize;
        let (xa, xb) = (net.points[a].offset_m, net.points[a + 1].offset_m);
        if !self.warm {
            return out.extend([(xa, 0.0), (xb, 0.0)]);
        }
        let (v, ch) = (&self.fixed.v, &self.chain);
        let [_, ra, _, rb] = span.vars;
        out.push((xa, pot(v, ra)));
        if sp.count > 0 {
            let chain = sp.first as usize..(sp.first + sp.count) as usize;
            out.extend(ch.x_m[chain.clone()].iter().copied().zip(ch.zr[chain].iter().copied()));
        }
        out.push((xb, pot(v, rb)));
    }
}

/// The return unknowns at the ends of the spans whose return leaks, ascending, and per span
/// the entries of its two ends among them (`NONE` where it does not leak or an end is no
/// unknown).
pub(super) fn earth_ends(net: &Network) -> (Vec<u32>, Vec<[u32; 2]>) {
    let leaks = |s: &super::super::network::Span| net.return_earth_s_per_m[s.conductor as usize] > 0.0;
    let mut unknowns: Vec<u32> =
        net.spans.iter().filter(|s| leaks(s)).flat_map(|s| [s.vars[1], s.vars[3]]).filter(|&i| i != NONE).collect();
    unknowns.sort_unstable();
    unknowns.dedup();
    let entry = |i: u32| unknowns.binary_search(&i).map_or(NONE, |e| e as u32);
    let ends =
        net.spans.iter().map(|s| if leaks(s) { [entry(s.vars[1]), entry(s.vars[3])] } else { [NONE; 2] }).collect();
    (unknowns, ends)
}

/// The resistance and leakage per metre of span `s`'s return: none where it is ideal.
pub(super) fn span_return(net: &Network, s: usize) -> (f64, f64) {
    let span = &net.spans[s];
    let k = span.conductor as usize;
    if span.ideal.ret() {
        (0.0, 0.0)
    } else {
        (net.conductors[k].return_ohm_per_m, net.return_earth_s_per_m[k])
    }
}
