//! Building the [`Network`]: the data validated, then the structure made in named steps:
//! 1. [`fixed_points`]: both ends of each conductor, link ends and substation points, sorted;
//! 2. [`ideal_joints`] and [`islands`]: which raw potentials are one node (zero-resistance
//!    links), and which are connected at all;
//! 3. [`Feeding`]: which islands an in-service substation feeds, which conductors can carry
//!    a vehicle, and the reference return of each fed part;
//! 4. [`Unknowns`]: one unknown per node of a fed island that is not a reference;
//! 5. [`Pattern`]: the sparsity of the condensed system (a clique per span, an edge per
//!    resistive link), its minimum-degree ordering (interleaved) and its symbolic
//!    factorisation;
//! 6. the fixed points, spans and branches in the final numbering, with their slots.
//!
//! A *raw* potential is one per fixed point and side before merging: `2·fp` for the
//! contact, `2·fp + 1` for the return.

use std::collections::BTreeMap;

use super::ldl::{ordered_pattern, LdlPattern, Slot};
use super::leaky;
use super::network::{Branch, DeviceLaw, DeviceOwner, EarthDevice, Feed, FixedPoint, Ideal, Network, Span, NONE};
use super::{
    Conductor, Earth, Earthing, Link, Position, Substation, IDEAL_OHM, IDEAL_SIDE_RATIO, POSITION_TOLERANCE_M,
};
use crate::error::{Error, Location, Result};
use crate::union_find::UnionFind;

/// Raw contact and return potentials of fixed point `fp`.
#[inline]
fn raw_contact(fp: usize) -> usize {
    2 * fp
}

/// See [`raw_contact`].
#[inline]
fn raw_return(fp: usize) -> usize {
    2 * fp + 1
}

impl Network {
    /// Validates the data and builds the structure. Error keys name the offending item,
    /// e.g. `substations[2].internal_ohm`.
    pub fn new(conductors: &[Conductor], links: &[Link], substations: &[Substation]) -> Result<Network> {
        Network::with_earth(conductors, links, substations, &Earth::default())
    }

    /// [`new`](Self::new) with the return circuit's connection to earth: leakage per
    /// conductor, substations' earthing, voltage limiters. Error keys name them too, e.g.
    /// `earth.limiters[1].ohm`.
    pub fn with_earth(
        conductors: &[Conductor],
        links: &[Link],
        substations: &[Substation],
        earth: &Earth,
    ) -> Result<Network> {
        validate(conductors, links, substations)?;
        validate_earth(conductors, substations, earth)?;
        Ok(network(conductors, links, substations, earth))
    }

    /// The same network with substation `substation` put in or out of service.
    pub fn with_in_service(&self, substation: usize, in_service: bool) -> Result<Network> {
        if substation >= self.substations.len() {
            return Err(Error::invalid(
                Location::key(format!("substations[{substation}]")),
                format!("substation index {substation} does not exist"),
            ));
        }
        let mut subs = self.substations.clone();
        subs[substation].in_service = in_service;
        Ok(network(&self.conductors, &self.links, &subs, &self.earth))
    }
}

/// Builds the structure of validated data.
fn network(conductors: &[Conductor], links: &[Link], substations: &[Substation], earth: &Earth) -> Network {
    let leak: Vec<f64> = (0..conductors.len()).map(|k| earth.return_s_per_m.get(k).copied().unwrap_or(0.0)).collect();
    let layout = fixed_points(conductors, links, substations, earth);
    let link_ends: Vec<(usize, usize)> = links.iter().map(|l| (layout.locate(l.from), layout.locate(l.to))).collect();
    let sub_fp: Vec<usize> = substations.iter().map(|s| layout.locate(s.at)).collect();
    let ideal: Vec<Ideal> = conductors.iter().map(ideal_sides).collect();
    let span_ideal = span_ideal_sides(conductors, &ideal, &layout);
    let mut merge = ideal_joints(&layout, &span_ideal, links, &link_ends);
    let mut island = islands(&layout, links, &link_ends);
    let mut feeding = Feeding::new(substations, &sub_fp, &mut island);
    let supplied = feeding.supplied_conductors(&layout, &mut island);
    let earthed = earthed_returns(&layout, substations, &sub_fp, earth, &leak);
    let grounded = feeding.reference_returns(substations, &sub_fp, &mut island, &mut merge, &earthed);
    let unknowns = Unknowns::number(substations, &sub_fp, &mut island, &mut merge, &feeding.fed, &grounded);
    let pattern = Pattern::new(&layout, links, &link_ends, &unknowns);
    let points = pattern.fixed_points(&layout, &unknowns);
    let spans = pattern.spans(conductors, &leak, &span_ideal, &layout, &points);
    let branches = pattern.branches();
    let feeds = sub_fp
        .iter()
        .zip(substations)
        .map(|(&fp, s)| Feed { point: fp as u32, active: s.in_service && points[fp].contact != NONE })
        .collect();
    let devices = earth_devices(&layout, substations, &sub_fp, earth, &points);
    let max_conductance_s = max_conductance(&spans, &branches, substations, &devices);
    let mut incident_s = incident_conductances(pattern.ldl.len(), &spans, &branches, substations, &sub_fp, &points);
    add_earth_incidence(&mut incident_s, &spans, &devices, &points);
    let voltage_scale_v = substations
        .iter()
        .filter(|s| s.in_service)
        .map(|s| s.no_load_voltage_v.max(s.inverter.map_or(0.0, |i| i.voltage_v)))
        .fold(1.0, f64::max);
    Network {
        conductors: conductors.to_vec(),
        links: links.to_vec(),
        substations: substations.to_vec(),
        conductor_points: layout.conductor_points,
        conductor_spans: pattern.conductor_spans,
        points,
        spans,
        branches,
        feeds,
        earth: earth.clone(),
        earthed: leak.iter().any(|&g| g > 0.0) || !devices.is_empty(),
        return_earth_s_per_m: leak,
        devices,
        supplied,
        merge_m: conductors.iter().zip(&ideal).map(|(c, &i)| merge_distance(c, i)).collect(),
        no_load_potential_v: pattern.no_load_potential_v,
        pattern: pattern.ldl,
        voltage_scale_v,
        max_conductance_s,
        incident_sum_s: incident_s.iter().sum(),
        incident_s,
    }
}

/// Per unknown, the sum of the conductances that meet at it (S): spans, links and
/// substations. The rounding of its current mismatch grows with it.
fn incident_conductances(
    n: usize,
    spans: &[Span],
    branches: &[Branch],
    substations: &[Substation],
    sub_fp: &[usize],
    points: &[FixedPoint],
) -> Vec<f64> {
    let mut g = vec![0.0; n];
    let mut add = |v: u32, x: f64| {
        if v != NONE && x.is_finite() {
            g[v as usize] += x;
        }
    };
    for sp in spans {
        let [ca, ra, cb, rb] = sp.vars;
        add(ca, sp.contact_s);
        add(cb, sp.contact_s);
        add(ra, sp.return_s);
        add(rb, sp.return_s);
    }
    for b in branches {
        add(b.a, b.conductance_s);
        add(b.b, b.conductance_s);
    }
    for (s, &fp) in substations.iter().zip(sub_fp) {
        let g_s = (1.0 / s.internal_ohm).max(s.inverter.map_or(0.0, |i| 1.0 / i.resistance_ohm));
        add(points[fp].contact, g_s);
        add(points[fp].ret, g_s);
    }
    g
}

/// The raw return potentials connected to earth: one of each leaking conductor's, those
/// of in-service substations that are earthed (directly or by a diode) and those of the
/// voltage limiters.
fn earthed_returns(
    layout: &Layout,
    substations: &[Substation],
    sub_fp: &[usize],
    earth: &Earth,
    leak: &[f64],
) -> Vec<usize> {
    let mut raw = Vec::new();
    for (k, &g) in leak.iter().enumerate() {
        if g > 0.0 {
            raw.push(raw_return(layout.range(k).start));
        }
    }
    for (s, (sub, &fp)) in substations.iter().zip(sub_fp).enumerate() {
        if sub.in_service && earth.earthing.get(s).is_some_and(|e| *e != Earthing::Floating) {
            raw.push(raw_return(fp));
        }
    }
    for l in &earth.limiters {
        raw.push(raw_return(layout.locate(l.at)));
    }
    raw
}

/// The substations' earthing and the voltage limiters as devices at their fixed points;
/// active where their return is an unknown (and, for a substation's, while in service).
fn earth_devices(
    layout: &Layout,
    substations: &[Substation],
    sub_fp: &[usize],
    earth: &Earth,
    points: &[FixedPoint],
) -> Vec<EarthDevice> {
    let mut devices = Vec::new();
    for (s, (sub, &fp)) in substations.iter().zip(sub_fp).enumerate() {
        let law = match earth.earthing.get(s).copied().unwrap_or_default() {
            Earthing::Floating => continue,
            Earthing::Earthed { ohm } => DeviceLaw::Resistor { ohm },
            Earthing::Diode { threshold_v, ohm } => DeviceLaw::Diode { threshold_v, ohm },
        };
        let active = sub.in_service && points[fp].ret != NONE;
        devices.push(EarthDevice { law, owner: DeviceOwner::Substation(s as u32), point: fp as u32, active });
    }
    for (i, l) in earth.limiters.iter().enumerate() {
        let fp = layout.locate(l.at);
        devices.push(EarthDevice {
            law: DeviceLaw::Limiter { threshold_v: l.threshold_v, ohm: l.ohm },
            owner: DeviceOwner::Limiter(i as u32),
            point: fp as u32,
            active: points[fp].ret != NONE,
        });
    }
    devices
}

/// The leakage shunts and earth devices in the conductances meeting at each unknown.
fn add_earth_incidence(g: &mut [f64], spans: &[Span], devices: &[EarthDevice], points: &[FixedPoint]) {
    let mut add = |v: u32, x: f64| {
        if v != NONE && x.is_finite() {
            g[v as usize] += x;
        }
    };
    for sp in spans {
        add(sp.vars[1], sp.return_shunt_s);
        add(sp.vars[3], sp.return_shunt_s);
    }
    for d in devices {
        add(points[d.point as usize].ret, 1.0 / d.law.ohm());
    }
}

/// The fixed points' offsets, conductor by conductor.
struct Layout {
    /// Fixed points of conductor k: `conductor_points[k]..conductor_points[k + 1]`.
    conductor_points: Vec<u32>,
    offsets_m: Vec<f64>,
}

impl Layout {
    fn len(&self) -> usize {
        self.offsets_m.len()
    }

    /// The fixed points of conductor `k`.
    fn range(&self, k: usize) -> std::ops::Range<usize> {
        self.conductor_points[k] as usize..self.conductor_points[k + 1] as usize
    }

    /// The fixed point nearest to `p` (the first of equals).
    fn locate(&self, p: Position) -> usize {
        let range = self.range(p.conductor);
        let mut best = range.start;
        for i in range {
            if (self.offsets_m[i] - p.offset_m).abs() < (self.offsets_m[best] - p.offset_m).abs() {
                best = i;
            }
        }
        best
    }
}

/// Step 1: fixed points per conductor (both ends, link ends, substation points), sorted,
/// points closer than the tolerance made one.
fn fixed_points(conductors: &[Conductor], links: &[Link], substations: &[Substation], earth: &Earth) -> Layout {
    let mut pts: Vec<Vec<f64>> = conductors.iter().map(|c| vec![0.0, c.length_m]).collect();
    let mut add = |p: Position| pts[p.conductor].push(p.offset_m.clamp(0.0, conductors[p.conductor].length_m));
    for l in links {
        add(l.from);
        add(l.to);
    }
    for s in substations {
        add(s.at);
    }
    for l in &earth.limiters {
        add(l.at);
    }
    let mut conductor_points = vec![0u32];
    let mut offsets_m = Vec::new();
    for (k, p) in pts.iter_mut().enumerate() {
        p.sort_by(|a, b| a.total_cmp(b));
        let mut last = f64::NEG_INFINITY;
        for &x in p.iter() {
            if x - last > POSITION_TOLERANCE_M {
                offsets_m.push(x);
                last = x;
            }
        }
        // The end keeps its exact offset even when a point sits within tolerance of it.
        if let Some(e) = offsets_m.last_mut() {
            *e = conductors[k].length_m;
        }
        conductor_points.push(offsets_m.len() as u32);
    }
    Layout { conductor_points, offsets_m }
}

/// A conductor's ideal sides: no more than [`IDEAL_OHM`] over its whole length, or no more
/// than [`IDEAL_SIDE_RATIO`] of the other side per metre (zero included).
fn ideal_sides(c: &Conductor) -> Ideal {
    let ideal = |r: f64, other: f64| r * c.length_m <= IDEAL_OHM || r <= IDEAL_SIDE_RATIO * other;
    match (ideal(c.contact_ohm_per_m, c.return_ohm_per_m), ideal(c.return_ohm_per_m, c.contact_ohm_per_m)) {
        (true, true) => Ideal::Both,
        (true, false) => Ideal::Contact,
        (false, true) => Ideal::Return,
        (false, false) => Ideal::Neither,
    }
}

/// The distance (m) within which two loads, or a load and a fixed point, share a node on
/// conductor `c`: where the line between them is at most [`IDEAL_OHM`] on each side that
/// is not ideal.
fn merge_distance(c: &Conductor, ideal: Ideal) -> f64 {
    let mut r_max: f64 = 0.0;
    if !ideal.contact() {
        r_max = r_max.max(c.contact_ohm_per_m);
    }
    if !ideal.ret() {
        r_max = r_max.max(c.return_ohm_per_m);
    }
    if r_max > 0.0 {
        (IDEAL_OHM / r_max).max(POSITION_TOLERANCE_M)
    } else {
        f64::INFINITY
    }
}

/// The ideal sides of each span (in layout order, conductor by conductor): its conductor's,
/// and any side of it at most [`IDEAL_OHM`] (two fixed points very close to each other).
fn span_ideal_sides(conductors: &[Conductor], ideal: &[Ideal], layout: &Layout) -> Vec<Ideal> {
    let mut out = Vec::new();
    for (k, c) in conductors.iter().enumerate() {
        let range = layout.range(k);
        for a in range.start..range.end - 1 {
            let len = layout.offsets_m[a + 1] - layout.offsets_m[a];
            let contact = ideal[k].contact() || c.contact_ohm_per_m * len <= IDEAL_OHM;
            let ret = ideal[k].ret() || c.return_ohm_per_m * len <= IDEAL_OHM;
            out.push(match (contact, ret) {
                (true, true) => Ideal::Both,
                (true, false) => Ideal::Contact,
                (false, true) => Ideal::Return,
                (false, false) => Ideal::Neither,
            });
        }
    }
    out
}

/// Step 2a: raw potentials joined by ideal links (at most [`IDEAL_OHM`]) and along ideal
/// sides of spans are one node.
fn ideal_joints(layout: &Layout, span_ideal: &[Ideal], links: &[Link], link_ends: &[(usize, usize)]) -> UnionFind {
    let mut merge = UnionFind::new(2 * layout.len());
    for (l, &(a, b)) in links.iter().zip(link_ends) {
        if l.contact_ohm <= IDEAL_OHM {
            merge.union(raw_contact(a), raw_contact(b));
        }
        if l.return_ohm <= IDEAL_OHM {
            merge.union(raw_return(a), raw_return(b));
        }
    }
    let mut span = 0;
    for k in 0..layout.conductor_points.len() - 1 {
        let range = layout.range(k);
        for i in range.start..range.end - 1 {
            if span_ideal[span].contact() {
                merge.union(raw_contact(i), raw_contact(i + 1));
            }
            if span_ideal[span].ret() {
                merge.union(raw_return(i), raw_return(i + 1));
            }
            span += 1;
        }
    }
    merge
}

/// Step 2b: raw potentials connected through conductors and links of any resistance.
fn islands(layout: &Layout, links: &[Link], link_ends: &[(usize, usize)]) -> UnionFind {
    let mut island = UnionFind::new(2 * layout.len());
    for k in 0..layout.conductor_points.len() - 1 {
        let range = layout.range(k);
        for i in range.start..range.end - 1 {
            island.union(raw_contact(i), raw_contact(i + 1));
            island.union(raw_return(i), raw_return(i + 1));
        }
    }
    // An open side (infinite resistance: a return bond's contact, a rail joint's return)
    // joins nothing.
    for (l, &(a, b)) in links.iter().zip(link_ends) {
        if l.contact_ohm.is_finite() {
            island.union(raw_contact(a), raw_contact(b));
        }
        if l.return_ohm.is_finite() {
            island.union(raw_return(a), raw_return(b));
        }
    }
    island
}

/// Step 3: what the in-service substations feed.
struct Feeding {
    /// By island root: an in-service substation is connected to it.
    fed: Vec<bool>,
    /// Islands joined through substations (a contact island and its return island).
    components: UnionFind,
}

impl Feeding {
    fn new(substations: &[Substation], sub_fp: &[usize], island: &mut UnionFind) -> Feeding {
        let mut fed = vec![false; island.len()];
        let mut components = UnionFind::new(island.len());
        for (s, &fp) in substations.iter().zip(sub_fp) {
            if s.in_service {
                let (ci, ri) = (island.find(raw_contact(fp)), island.find(raw_return(fp)));
                fed[ci] = true;
                fed[ri] = true;
                components.union(ci, ri);
            }
        }
        Feeding { fed, components }
    }

    /// Per conductor: its contact and return are fed, by one component.
    fn supplied_conductors(&mut self, layout: &Layout, island: &mut UnionFind) -> Vec<bool> {
        (0..layout.conductor_points.len() - 1)
            .map(|k| {
                let fp = layout.conductor_points[k] as usize;
                let (ci, ri) = (island.find(raw_contact(fp)), island.find(raw_return(fp)));
                self.fed[ci] && self.fed[ri] && self.components.same(ci, ri)
            })
            .collect()
    }

    /// By merge class: the reference return of each fed component, the first in-service
    /// substation's.
    fn reference_returns(
        &mut self,
        substations: &[Substation],
        sub_fp: &[usize],
        island: &mut UnionFind,
        merge: &mut UnionFind,
        earthed: &[usize],
    ) -> Vec<bool> {
        let mut grounded = vec![false; island.len()];
        let mut has_reference = vec![false; island.len()];
        // A component connected to earth has earth as its reference: every return is an
        // unknown.
        for &raw in earthed {
            let c = self.components.find(island.find(raw));
            has_reference[c] = true;
        }
        for (s, &fp) in substations.iter().zip(sub_fp) {
            if s.in_service {
                let c = self.components.find(island.find(raw_return(fp)));
                if !has_reference[c] {
                    has_reference[c] = true;
                    grounded[merge.find(raw_return(fp))] = true;
                }
            }
        }
        grounded
    }
}

/// Step 4: the unknowns, numbered in raw order (before the ordering of step 5).
struct Unknowns {
    /// Unknown of each raw potential (`NONE` when not in the system).
    of_raw: Vec<u32>,
    /// No-load potential of each unknown (V): the highest no-load voltage of its island's
    /// substations on a contact, 0 on a return.
    no_load_v: Vec<f64>,
}

impl Unknowns {
    /// One unknown per merge class in a fed island that is not a reference.
    fn number(
        substations: &[Substation],
        sub_fp: &[usize],
        island: &mut UnionFind,
        merge: &mut UnionFind,
        fed: &[bool],
        grounded: &[bool],
    ) -> Unknowns {
        let nraw = island.len();
        let mut island_u0 = vec![0.0f64; nraw];
        for (s, &fp) in substations.iter().zip(sub_fp) {
            if s.in_service {
                let ci = island.find(raw_contact(fp));
                island_u0[ci] = island_u0[ci].max(s.no_load_voltage_v);
            }
        }
        let mut of_class = vec![NONE; nraw];
        let mut no_load_v = Vec::new();
        for raw in 0..nraw {
            let cls = merge.find(raw);
            let isl = island.find(raw);
            if cls == raw && fed[isl] && !grounded[cls] {
                of_class[cls] = no_load_v.len() as u32;
                no_load_v.push(if raw % 2 == 0 { island_u0[isl] } else { 0.0 });
            }
        }
        let of_raw = (0..nraw).map(|raw| of_class[merge.find(raw)]).collect();
        Unknowns { of_raw, no_load_v }
    }

    /// The unknowns (cA, rA, cB, rB) of the ends of the span from fixed point `a`.
    fn of_span(&self, a: usize) -> [u32; 4] {
        let r = &self.of_raw;
        [r[raw_contact(a)], r[raw_return(a)], r[raw_contact(a + 1)], r[raw_return(a + 1)]]
    }
}

/// Edges of the clique on `vars` that are in the system.
fn add_clique(vars: &[u32], edges: &mut Vec<(u32, u32)>) {
    for i in 0..vars.len() {
        for j in i + 1..vars.len() {
            if vars[i] != NONE && vars[j] != NONE && vars[i] != vars[j] {
                edges.push((vars[i], vars[j]));
            }
        }
    }
}

/// Step 5: the condensed system's pattern, ordered and factored symbolically.
struct Pattern {
    ldl: LdlPattern,
    /// Final number of each unknown of step 4 (`NONE` stays `NONE`).
    new_of: Vec<u32>,
    /// Spans of conductor k: `conductor_spans[k]..conductor_spans[k + 1]`.
    conductor_spans: Vec<u32>,
    /// Resistive branches: their two unknowns (numbers of step 4) and conductance (S).
    branch_ends: Vec<(u32, u32, f64)>,
    /// No-load potentials (V) in the final numbering.
    no_load_potential_v: Vec<f64>,
}

impl Pattern {
    /// Each span is a clique on its four end unknowns (vehicles inside couple them all);
    /// each resistive link side is an edge between its ends.
    fn new(layout: &Layout, links: &[Link], link_ends: &[(usize, usize)], unknowns: &Unknowns) -> Pattern {
        let mut edges: Vec<(u32, u32)> = Vec::new();
        let mut conductor_spans = vec![0u32];
        for k in 0..layout.conductor_points.len() - 1 {
            let range = layout.range(k);
            for a in range.start..range.end - 1 {
                add_clique(&unknowns.of_span(a), &mut edges);
            }
            conductor_spans.push(conductor_spans[k] + (range.len() - 1) as u32);
        }
        let mut branch_ends = Vec::new();
        for (l, &(a, b)) in links.iter().zip(link_ends) {
            let sides = [(l.contact_ohm, raw_contact(a), raw_contact(b)), (l.return_ohm, raw_return(a), raw_return(b))];
            for (ohm, raw_a, raw_b) in sides {
                if ohm > IDEAL_OHM && ohm.is_finite() {
                    let (va, vb) = (unknowns.of_raw[raw_a], unknowns.of_raw[raw_b]);
                    add_clique(&[va, vb], &mut edges);
                    branch_ends.push((va, vb, 1.0 / ohm));
                }
            }
        }
        // Order (minimum degree, interleaved), renumber, factor symbolically; a point's
        // contact and return, where both are unknowns, go in one block.
        let n = unknowns.no_load_v.len();
        let pairs: Vec<(u32, u32)> = (0..layout.len())
            .map(|i| (unknowns.of_raw[raw_contact(i)], unknowns.of_raw[raw_return(i)]))
            .filter(|&(c, r)| c != NONE && r != NONE)
            .collect();
        let (ldl, new_of) = ordered_pattern(n, &edges, &pairs);
        let mut no_load_potential_v = vec![0.0; ldl.len()];
        for (old, &x) in unknowns.no_load_v.iter().enumerate() {
            no_load_potential_v[new_of[old] as usize] = x;
        }
        Pattern { ldl, new_of, conductor_spans, branch_ends, no_load_potential_v }
    }

    /// The final number of an unknown of step 4.
    fn renumber(&self, v: u32) -> u32 {
        if v == NONE {
            NONE
        } else {
            self.new_of[v as usize]
        }
    }

    /// Step 6a: the fixed points in the final numbering, with their slots and nodes.
    fn fixed_points(&self, layout: &Layout, unknowns: &Unknowns) -> Vec<FixedPoint> {
        let mut node_of: BTreeMap<(u32, u32), u32> = BTreeMap::new();
        (0..layout.len())
            .map(|i| {
                let contact = self.renumber(unknowns.of_raw[raw_contact(i)]);
                let ret = self.renumber(unknowns.of_raw[raw_return(i)]);
                FixedPoint {
                    offset_m: layout.offsets_m[i],
                    contact,
                    ret,
                    node: *node_of.entry((contact, ret)).or_insert(i as u32),
                    diag_c: self.ldl.slot(contact, contact),
                    diag_r: self.ldl.slot(ret, ret),
                    pair: self.ldl.pair_slot(contact, ret),
                }
            })
            .collect()
    }

    /// Step 6b: the spans, with their conductances and the slots of their 4×4 blocks.
    fn spans(
        &self,
        conductors: &[Conductor],
        leak: &[f64],
        span_ideal: &[Ideal],
        layout: &Layout,
        points: &[FixedPoint],
    ) -> Vec<Span> {
        let mut spans = Vec::with_capacity(points.len());
        // An ideal side has no conductance: its ends are one unknown.
        let conductance = |ideal: bool, ohm_per_m: f64, len: f64| if ideal { 0.0 } else { 1.0 / (ohm_per_m * len) };
        for (k, c) in conductors.iter().enumerate() {
            let range = layout.range(k);
            for a in range.start..range.end - 1 {
                let len = points[a + 1].offset_m - points[a].offset_m;
                let vars = [points[a].contact, points[a].ret, points[a + 1].contact, points[a + 1].ret];
                let ideal = span_ideal[spans.len()];
                // The return as the π of a leaky line (its series conductance is 1/(rL)
                // without leakage); on an ideal return the leakage is lumped at the ends.
                let r = if ideal.ret() { 0.0 } else { c.return_ohm_per_m };
                let return_s = if ideal.ret() { 0.0 } else { leaky::series_s(r, leak[k], len) };
                spans.push(Span {
                    conductor: k as u32,
                    a: a as u32,
                    contact_s: conductance(ideal.contact(), c.contact_ohm_per_m, len),
                    return_s,
                    return_shunt_s: leaky::shunt_s(r, leak[k], len),
                    ideal,
                    vars,
                    slots: self.block_slots(&vars),
                });
            }
        }
        spans
    }

    /// Slots of a span's 4×4 block: 4 diagonals, then (0,1) (0,2) (0,3) (1,2) (1,3) (2,3).
    fn block_slots(&self, v: &[u32; 4]) -> [Slot; 10] {
        let mut sl = [Slot::NONE; 10];
        for i in 0..4 {
            sl[i] = self.ldl.slot(v[i], v[i]);
        }
        let pairs = [(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)];
        for (q, &(i, j)) in pairs.iter().enumerate() {
            sl[4 + q] = self.ldl.pair_slot(v[i], v[j]);
        }
        sl
    }

    /// Step 6c: the resistive branches in the final numbering.
    fn branches(&self) -> Vec<Branch> {
        self.branch_ends
            .iter()
            .map(|&(a, b, conductance_s)| {
                let (a, b) = (self.renumber(a), self.renumber(b));
                Branch {
                    a,
                    b,
                    conductance_s,
                    pair: self.ldl.pair_slot(a, b),
                    da: self.ldl.slot(a, a),
                    db: self.ldl.slot(b, b),
                }
            })
            .collect()
    }
}

/// Largest conductance of the fixed system (S): spans, links, substations' branches.
fn max_conductance(spans: &[Span], branches: &[Branch], substations: &[Substation], devices: &[EarthDevice]) -> f64 {
    spans
        .iter()
        .map(|s| s.contact_s)
        .chain(spans.iter().map(|s| s.return_s))
        .chain(spans.iter().map(|s| s.return_shunt_s))
        .chain(devices.iter().map(|d| 1.0 / d.law.ohm()))
        .chain(branches.iter().map(|b| b.conductance_s))
        .chain(substations.iter().map(|s| 1.0 / s.internal_ohm))
        .chain(substations.iter().filter_map(|s| s.inverter.map(|i| 1.0 / i.resistance_ohm)))
        .filter(|g| g.is_finite())
        .fold(0.0, f64::max)
}

/// Resistances (Ω) of a substation's source: from a nanohm to a megohm (a link's from 0,
/// an ideal joint, to a megohm). Beyond, the solver's arithmetic leaves the range of
/// doubles.
pub const RESISTANCE_RANGE_OHM: (f64, f64) = (1e-9, 1e6);
/// Resistances of a conductor per metre (Ω/m): zero (an ideal side) to 1000 Ω/km. Sides
/// far below the other, or of at most a nanohm in all, are ideal joints (`network`).
pub const RESISTANCE_RANGE_OHM_PER_M: (f64, f64) = (0.0, 1.0);
/// Source voltages (V): from 1 V to above any DC railway system (600 to 3000 V in use).
/// A source of a millivolt made a 500 kW load draw 5e8 A.
pub const SOURCE_VOLTAGE_RANGE_V: (f64, f64) = (1.0, MAX_SOURCE_VOLTAGE_V);
/// Highest source voltage (V).
pub const MAX_SOURCE_VOLTAGE_V: f64 = 10_000.0;

/// A value within `range` (inclusive); `unit` for the message.
fn check_range(v: f64, range: (f64, f64), key: String, what: &str, unit: &str) -> Result<()> {
    if v.is_finite() && v >= range.0 && v <= range.1 {
        Ok(())
    } else {
        Err(Error::invalid(
            Location::key(key),
            format!("{what} must be from {:e} to {:e} {unit}, got {v:e}", range.0, range.1),
        ))
    }
}

fn check_positive(v: f64, key: String, what: &str) -> Result<()> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(Error::invalid(Location::key(key), format!("{what} must be a positive number, got {v}")))
    }
}

fn check_non_negative(v: f64, key: String, what: &str) -> Result<()> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(Error::invalid(Location::key(key), format!("{what} must be zero or positive, got {v}")))
    }
}

/// Checks that a position lies on an existing conductor.
fn check_position(conductors: &[Conductor], p: Position, key: &str) -> Result<()> {
    let Some(c) = conductors.get(p.conductor) else {
        return Err(Error::invalid(
            Location::key(key),
            format!("conductor index {} does not exist ({} conductors)", p.conductor, conductors.len()),
        ));
    };
    if !p.offset_m.is_finite() || p.offset_m < -POSITION_TOLERANCE_M || p.offset_m > c.length_m + POSITION_TOLERANCE_M {
        return Err(Error::invalid(
            Location::key(key),
            format!("position {} m is outside conductor {} (0 to {} m)", p.offset_m, p.conductor, c.length_m),
        ));
    }
    Ok(())
}

fn validate(conductors: &[Conductor], links: &[Link], substations: &[Substation]) -> Result<()> {
    for (i, c) in conductors.iter().enumerate() {
        check_positive(c.length_m, format!("conductors[{i}].length_m"), "conductor length")?;
        // Both ends must stay apart as fixed points (a conductor of 1e-9 m had its ends merged
        // and its span fell outside the factorisation's pattern: a panic found by fuzzing).
        if c.length_m <= POSITION_TOLERANCE_M {
            return Err(Error::invalid(
                Location::key(format!("conductors[{i}].length_m")),
                format!(
                    "conductor length must be more than {POSITION_TOLERANCE_M:e} m (the position tolerance), got {:e}",
                    c.length_m
                ),
            ));
        }
        // Zero is an ideal side (a published case that gives only the loop resistance).
        for (ohm_per_m, side) in [(c.contact_ohm_per_m, "contact"), (c.return_ohm_per_m, "return")] {
            let what = format!("{side} resistance");
            check_range(
                ohm_per_m,
                RESISTANCE_RANGE_OHM_PER_M,
                format!("conductors[{i}].{side}_ohm_per_km"),
                &what,
                "Ω/m",
            )?;
        }
    }
    for (i, l) in links.iter().enumerate() {
        check_position(conductors, l.from, &format!("links[{i}].from"))?;
        check_position(conductors, l.to, &format!("links[{i}].to"))?;
        // An infinite side is open: a return bond (contact open) or a rail joint (return open).
        if l.contact_ohm == f64::INFINITY && l.return_ohm == f64::INFINITY {
            return Err(Error::invalid(
                Location::key(format!("links[{i}]")),
                "a link open on both sides (infinite contact and return resistance) joins nothing",
            ));
        }
        let open = |ohm: f64| ohm == f64::INFINITY;
        if !open(l.contact_ohm) {
            check_non_negative(l.contact_ohm, format!("links[{i}].contact_ohm"), "link contact resistance")?;
        }
        if !open(l.return_ohm) {
            check_non_negative(l.return_ohm, format!("links[{i}].return_ohm"), "link return resistance")?;
        }
        for (ohm, side) in [(l.contact_ohm, "contact"), (l.return_ohm, "return")].into_iter().filter(|x| !open(x.0)) {
            let what = format!("a link's {side} resistance (0: an ideal joint)");
            check_range(ohm, (0.0, RESISTANCE_RANGE_OHM.1), format!("links[{i}].{side}_ohm"), &what, "Ω")?;
        }
    }
    for (i, s) in substations.iter().enumerate() {
        validate_substation(conductors, s, i)?;
    }
    Ok(())
}

fn validate_substation(conductors: &[Conductor], s: &Substation, i: usize) -> Result<()> {
    check_position(conductors, s.at, &format!("substations[{i}].at"))?;
    check_positive(s.no_load_voltage_v, format!("substations[{i}].no_load_voltage_v"), "no-load voltage")?;
    check_positive(s.internal_ohm, format!("substations[{i}].internal_ohm"), "internal resistance")?;
    let key = |field: &str| format!("substations[{i}].{field}");
    check_range(s.internal_ohm, RESISTANCE_RANGE_OHM, key("internal_ohm"), "internal resistance", "Ω")?;
    let volts = SOURCE_VOLTAGE_RANGE_V;
    check_range(s.no_load_voltage_v, volts, key("no_load_voltage_v"), "no-load voltage", "V")?;
    if !(s.current_limit_a > 0.0) {
        return Err(Error::invalid(
            Location::key(format!("substations[{i}].current_limit_a")),
            format!("current limit must be positive, got {}", s.current_limit_a),
        ));
    }
    if let Some(inv) = s.inverter {
        check_positive(inv.voltage_v, format!("substations[{i}].inverter_voltage_v"), "inverter voltage")?;
        check_positive(inv.resistance_ohm, format!("substations[{i}].inverter_ohm"), "inverter resistance")?;
        check_range(inv.resistance_ohm, RESISTANCE_RANGE_OHM, key("inverter_ohm"), "inverter resistance", "Ω")?;
        check_range(inv.voltage_v, volts, key("inverter_voltage_v"), "inverter voltage", "V")?;
        if inv.voltage_v < s.no_load_voltage_v {
            return Err(Error::invalid(
                Location::key(format!("substations[{i}].inverter_voltage_v")),
                format!(
                    "inverter voltage {} V is below the no-load voltage {} V: the two branches would overlap",
                    inv.voltage_v, s.no_load_voltage_v
                ),
            ));
        }
    }
    Ok(())
}

/// Conductances of the return to earth (S/m): zero (none) to 1000 S/km, above any
/// track's (closed formation in streets is about 2.5 S/km per track).
pub const EARTH_CONDUCTANCE_RANGE_S_PER_M: (f64, f64) = (0.0, 1.0);
/// Resistances of an earthing or a voltage limiter (Ω): from 0.1 mΩ to a megohm.
pub const EARTHING_RANGE_OHM: (f64, f64) = (1e-4, 1e6);
/// Thresholds of earthing diodes and voltage limiters (V): 0 to the highest source voltage.
pub const EARTHING_THRESHOLD_RANGE_V: (f64, f64) = (0.0, MAX_SOURCE_VOLTAGE_V);

fn validate_earth(conductors: &[Conductor], substations: &[Substation], earth: &Earth) -> Result<()> {
    let count = |n: usize, of: usize, key: &str, what: &str| {
        if n == 0 || n == of {
            Ok(())
        } else {
            Err(Error::invalid(Location::key(key), format!("{n} {what} given for {of}: give one each, or none")))
        }
    };
    count(earth.return_s_per_m.len(), conductors.len(), "earth.return_s_per_m", "return conductances")?;
    count(earth.earthing.len(), substations.len(), "earth.earthing", "earthings")?;
    for (k, &g) in earth.return_s_per_m.iter().enumerate() {
        let key = format!("conductors[{k}].rail_earth_s_per_km");
        check_range(g, EARTH_CONDUCTANCE_RANGE_S_PER_M, key, "the return's conductance to earth", "S/m")?;
    }
    for (s, e) in earth.earthing.iter().enumerate() {
        let key = |f: &str| format!("substations[{s}].{f}");
        match *e {
            Earthing::Floating => {}
            Earthing::Earthed { ohm } => {
                check_range(ohm, EARTHING_RANGE_OHM, key("earthing_ohm"), "earthing resistance", "Ω")?
            }
            Earthing::Diode { threshold_v, ohm } => {
                check_range(ohm, EARTHING_RANGE_OHM, key("earthing_ohm"), "earthing resistance", "Ω")?;
                let what = "earthing diode threshold";
                check_range(threshold_v, EARTHING_THRESHOLD_RANGE_V, key("earthing_threshold_v"), what, "V")?;
            }
        }
    }
    for (i, l) in earth.limiters.iter().enumerate() {
        check_position(conductors, l.at, &format!("voltage_limiters[{i}].at"))?;
        check_range(l.ohm, EARTHING_RANGE_OHM, format!("voltage_limiters[{i}].ohm"), "limiter resistance", "Ω")?;
        let what = "limiter threshold";
        check_range(
            l.threshold_v,
            EARTHING_THRESHOLD_RANGE_V,
            format!("voltage_limiters[{i}].threshold_v"),
            what,
            "V",
        )?;
    }
    Ok(())
}
