//! Random networks solved by railwatt and by ngspice (DC operating point); the pantograph
//! voltages must agree to 0.01 V.
//!
//! The netlist is built here from the network description alone (own node list, own merging
//! of ideal joints). Vehicles are nonlinear B sources I = P(V)/V. Substations and voltage
//! limits are piecewise: the netlist uses the piece railwatt found, and the test checks that
//! the ngspice solution lies inside that piece (a blocked diode sees at least U0, a conducting
//! one carries current into the line, a vehicle at its voltage limit injects between 0 and
//! |P|/U_max), so a wrong active set cannot pass.
//!
//! ngspice must be installed; set RAILWATT_SKIP_NGSPICE=1 to skip where it cannot be.

use std::collections::HashMap;
use std::fmt::Write as _;

#[path = "common/spice.rs"]
mod spice;
use spice::{ngspice_required, random_conductors, run_ngspice, solve_halving, Rng};

use railwatt_core::supply::{
    Conductor, Inverter, Link, Position, Solution, Substation, SubstationState, SupplyNetwork, TractionLimit,
    TrainLoad, TrainState, BALANCE_TOLERANCE, POSITION_TOLERANCE_M,
};

/// Resistances up to this (Ohm) are shorts in the netlist: their ends are one node. Far
/// below anything in the ordinary cases; in the near-ideal ones it neglects at most 1 mV
/// at 1000 A, and keeps ngspice's matrix regular.
const SHORT_OHM: f64 = 1e-6;

/// A conductor side this many times below the other per metre is a short too (its share
/// of the loop resistance neglected, as railwatt does).
const SHORT_SIDE_RATIO: f64 = 1e-4;

/// The contact and return resistances (Ohm) of `len` metres of conductor `c`, a side far
/// below the other a short (0).
fn segment_ohm(c: &Conductor, len: f64) -> (f64, f64) {
    let (rc, rr) = (c.contact_ohm_per_m, c.return_ohm_per_m);
    let side = |r: f64, other: f64| if r <= SHORT_SIDE_RATIO * other { 0.0 } else { r * len };
    (side(rc, rr), side(rr, rc))
}

#[derive(Debug, Clone)]
struct Case {
    conductors: Vec<Conductor>,
    links: Vec<Link>,
    subs: Vec<Substation>,
    trains: Vec<TrainLoad>,
}

fn random_case(rng: &mut Rng) -> Case {
    let nc = rng.int(1, 4);
    let conductors = random_conductors(rng, nc, (500.0, 5000.0), (0.05, 0.2), (0.01, 0.05));
    let mut fixed: Vec<Position> = Vec::new();
    for (k, c) in conductors.iter().enumerate() {
        fixed.push(Position::new(k, 0.0));
        fixed.push(Position::new(k, c.length_m));
    }
    let rand_pos = |rng: &mut Rng, fixed: &[Position]| -> Position {
        if rng.chance(0.25) && !fixed.is_empty() {
            fixed[rng.int(0, fixed.len() - 1)]
        } else {
            let k = rng.int(0, nc - 1);
            Position::new(k, rng.range(0.0, conductors[k].length_m))
        }
    };
    let ohm = |rng: &mut Rng| if rng.chance(0.4) { 0.0 } else { rng.range(0.001, 0.05) };
    let mut links = Vec::new();
    // Track junctions: conductor k's end to k+1's start (sometimes left open).
    for (k, cond) in conductors.iter().enumerate().take(nc - 1) {
        if rng.chance(0.85) {
            let (c, r) = (ohm(rng), ohm(rng));
            links.push(Link {
                from: Position::new(k, cond.length_m),
                to: Position::new(k + 1, 0.0),
                contact_ohm: c,
                return_ohm: r,
            });
        }
    }
    // Cross-bonds between random points (meshes), some contact-only in effect.
    for _ in 0..rng.int(0, 4) {
        let a = rand_pos(rng, &fixed);
        let b = rand_pos(rng, &fixed);
        let ret = if rng.chance(0.2) { 50.0 } else { ohm(rng) };
        links.push(Link { from: a, to: b, contact_ohm: ohm(rng), return_ohm: ret });
        fixed.push(a);
        fixed.push(b);
    }
    let mut subs = Vec::new();
    for _ in 0..rng.int(1, 6) {
        let p = rand_pos(rng, &fixed);
        let u0 = rng.range(750.0, 850.0);
        let ri = rng.range(0.02, 0.1);
        let mut s = Substation::diode(p, u0, ri);
        if rng.chance(0.4) {
            s.inverter = Some(if rng.chance(0.5) {
                Inverter { voltage_v: u0, resistance_ohm: ri }
            } else {
                Inverter { voltage_v: u0 + rng.range(0.0, 30.0), resistance_ohm: ri * rng.range(1.0, 2.0) }
            });
        }
        if rng.chance(0.15) {
            s.current_limit_a = rng.range(800.0, 3000.0);
        }
        if rng.chance(0.1) {
            s.in_service = false;
        }
        subs.push(s);
        fixed.push(p);
    }
    let mut trains = Vec::new();
    for _ in 0..rng.int(1, 40) {
        let p = rand_pos(rng, &fixed);
        let power = if rng.chance(0.6) { rng.range(0.0, 1.2e6) } else { -rng.range(0.0, 1.2e6) };
        let mut t = TrainLoad::new(p, power);
        if power < 0.0 && rng.chance(0.7) {
            t.max_voltage_v = rng.range(860.0, 950.0);
        }
        if power > 0.0 && rng.chance(0.4) {
            t.traction_limit = Some(TractionLimit::new(rng.range(550.0, 650.0), rng.range(420.0, 520.0)));
        }
        trains.push(t);
    }
    Case { conductors, links, subs, trains }
}

/// The netlist's own node bookkeeping: points per conductor, ideal joints merged.
struct Nodes {
    points: Vec<Vec<f64>>,
    parent: Vec<usize>,
    base: Vec<usize>,
}

impl Nodes {
    fn new(case: &Case) -> Nodes {
        let mut points: Vec<Vec<f64>> = case.conductors.iter().map(|c| vec![0.0, c.length_m]).collect();
        let mut add = |p: Position| points[p.conductor].push(p.offset_m);
        case.links.iter().for_each(|l| {
            add(l.from);
            add(l.to)
        });
        case.subs.iter().for_each(|s| add(s.at));
        case.trains.iter().for_each(|t| add(t.at));
        let mut base = Vec::new();
        let mut n = 0;
        for p in points.iter_mut() {
            p.sort_by(|a, b| a.partial_cmp(b).unwrap());
            let mut q: Vec<f64> = Vec::new();
            for &x in p.iter() {
                if q.last().is_none_or(|&l| x - l > POSITION_TOLERANCE_M) {
                    q.push(x);
                }
            }
            *p = q;
            base.push(n);
            n += 2 * p.len();
        }
        let mut nodes = Nodes { points, parent: (0..n).collect(), base };
        for l in &case.links {
            let (a, b) = (nodes.index(l.from), nodes.index(l.to));
            if l.contact_ohm <= SHORT_OHM {
                nodes.union(2 * a, 2 * b);
            }
            if l.return_ohm <= SHORT_OHM {
                nodes.union(2 * a + 1, 2 * b + 1);
            }
        }
        for (k, c) in case.conductors.iter().enumerate() {
            let pts = nodes.points[k].clone();
            for i in 0..pts.len() - 1 {
                let (a, b) = (nodes.base[k] / 2 + i, nodes.base[k] / 2 + i + 1);
                let (rc, rr) = segment_ohm(c, pts[i + 1] - pts[i]);
                if rc <= SHORT_OHM {
                    nodes.union(2 * a, 2 * b);
                }
                if rr <= SHORT_OHM {
                    nodes.union(2 * a + 1, 2 * b + 1);
                }
            }
        }
        nodes
    }
    /// Point index of a position (nearest point of its conductor).
    fn index(&self, p: Position) -> usize {
        let pts = &self.points[p.conductor];
        let i = (0..pts.len())
            .min_by(|&a, &b| (pts[a] - p.offset_m).abs().partial_cmp(&(pts[b] - p.offset_m).abs()).unwrap())
            .unwrap();
        self.base[p.conductor] / 2 + i
    }
    fn find(&mut self, mut x: usize) -> usize {
        while self.parent[x] != x {
            x = self.parent[x];
        }
        x
    }
    fn union(&mut self, a: usize, b: usize) {
        let (ra, rb) = (self.find(a), self.find(b));
        self.parent[ra.max(rb)] = ra.min(rb);
    }
    fn contact(&mut self, point: usize) -> String {
        format!("n{}", self.find(2 * point))
    }
    fn ret(&mut self, point: usize) -> String {
        format!("n{}", self.find(2 * point + 1))
    }
}

fn netlist(case: &Case, net: &SupplyNetwork, sol: &Solution) -> (String, Vec<String>) {
    let mut nodes = Nodes::new(case);
    let mut s = String::from("railwatt random network\n");
    let mut seen_nodeset: HashMap<String, f64> = HashMap::new();
    let mut el = 0;
    // Conductor segments.
    for (k, c) in case.conductors.iter().enumerate() {
        let pts = nodes.points[k].clone();
        for i in 0..pts.len() - 1 {
            let len = pts[i + 1] - pts[i];
            let (a, b) = (nodes.base[k] / 2 + i, nodes.base[k] / 2 + i + 1);
            let (rc, rr) = segment_ohm(c, len);
            for (ohm, (na, nb)) in [(rc, (nodes.contact(a), nodes.contact(b))), (rr, (nodes.ret(a), nodes.ret(b)))] {
                if ohm <= SHORT_OHM {
                    continue; // a short: its ends are one node
                }
                el += 1;
                writeln!(s, "R{el} {na} {nb} {ohm:.15e}").unwrap();
            }
        }
        for (i, &x) in pts.iter().enumerate() {
            let p = nodes.base[k] / 2 + i;
            let (vc, vr) = net.potential_at(Position::new(k, x));
            seen_nodeset.insert(nodes.contact(p), vc);
            seen_nodeset.insert(nodes.ret(p), vr);
        }
    }
    for l in &case.links {
        let (a, b) = (nodes.index(l.from), nodes.index(l.to));
        if l.contact_ohm > SHORT_OHM {
            el += 1;
            writeln!(s, "R{el} {} {} {:.15e}", nodes.contact(a), nodes.contact(b), l.contact_ohm).unwrap();
        }
        if l.return_ohm > SHORT_OHM {
            el += 1;
            writeln!(s, "R{el} {} {} {:.15e}", nodes.ret(a), nodes.ret(b), l.return_ohm).unwrap();
        }
    }
    // Reference: in each connected part, the return at its first in-service substation.
    let mut comp: Vec<usize> = (0..nodes.parent.len()).collect();
    fn root(c: &mut [usize], mut x: usize) -> usize {
        while c[x] != x {
            x = c[x];
        }
        x
    }
    let mut join = |nodes: &mut Nodes, a: usize, b: usize| {
        let (a, b) = (nodes.find(a), nodes.find(b));
        let (ra, rb) = (root(&mut comp, a), root(&mut comp, b));
        comp[ra.max(rb)] = ra.min(rb);
    };
    for k in 0..case.conductors.len() {
        for i in 0..nodes.points[k].len() - 1 {
            let (a, b) = (nodes.base[k] / 2 + i, nodes.base[k] / 2 + i + 1);
            join(&mut nodes, 2 * a, 2 * b);
            join(&mut nodes, 2 * a + 1, 2 * b + 1);
        }
    }
    for l in &case.links {
        let (a, b) = (nodes.index(l.from), nodes.index(l.to));
        join(&mut nodes, 2 * a, 2 * b);
        join(&mut nodes, 2 * a + 1, 2 * b + 1);
    }
    for sub in case.subs.iter().filter(|s| s.in_service) {
        let p = nodes.index(sub.at);
        join(&mut nodes, 2 * p, 2 * p + 1);
    }
    let mut grounded = std::collections::HashSet::new();
    for (j, sub) in case.subs.iter().enumerate().filter(|(_, s)| s.in_service) {
        let p = nodes.index(sub.at);
        let r = nodes.find(2 * p + 1);
        if grounded.insert(root(&mut comp, r)) {
            writeln!(s, "Vgnd{j} {} 0 0", nodes.ret(p)).unwrap();
        }
    }
    // Parts no substation feeds carry no current: pin them so the matrix stays regular.
    for x in 0..nodes.parent.len() {
        let r = nodes.find(x);
        if grounded.insert(root(&mut comp, r)) {
            writeln!(s, "Vpin{x} n{r} 0 0").unwrap();
        }
    }
    for (j, sub) in case.subs.iter().enumerate() {
        let p = nodes.index(sub.at);
        let (c, r) = (nodes.contact(p), nodes.ret(p));
        match sol.substations[j].state {
            SubstationState::Rectifying => {
                writeln!(s, "Vs{j} s{j} {r} {:.15e}\nRs{j} s{j} {c} {:.15e}", sub.no_load_voltage_v, sub.internal_ohm)
                    .unwrap()
            }
            SubstationState::Inverting => {
                let inv = sub.inverter.unwrap();
                writeln!(s, "Vs{j} s{j} {r} {:.15e}\nRs{j} s{j} {c} {:.15e}", inv.voltage_v, inv.resistance_ohm)
                    .unwrap()
            }
            SubstationState::CurrentLimited => {
                let i = sol.substations[j].current_a.signum() * sub.current_limit_a;
                writeln!(s, "Is{j} {r} {c} {i:.15e}").unwrap()
            }
            SubstationState::Blocked | SubstationState::OutOfService => {}
        }
    }
    // Vehicles: constant-power B sources; one voltage source per node pair held at a limit.
    let mut clamps: HashMap<(String, String), (usize, f64)> = HashMap::new();
    let mut probes = Vec::new();
    for (i, t) in case.trains.iter().enumerate() {
        let p = nodes.index(t.at);
        let (c, r) = (nodes.contact(p), nodes.ret(p));
        probes.push(format!("t{i}"));
        match sol.trains[i].state {
            TrainState::Normal | TrainState::TractionLimited => {
                let pw = t.power_w;
                let expr = match t.traction_limit.filter(|_| pw > 0.0) {
                    Some(l) => format!(
                        "(V({c},{r}) >= {uf:.15e} ? {pw:.15e}/V({c},{r}) : (V({c},{r}) > {u0:.15e} ? \
                         {pw:.15e}*(V({c},{r})-{u0:.15e})/({span:.15e}*V({c},{r})) : 0))",
                        uf = l.u_full_v,
                        u0 = l.u_zero_v,
                        span = l.u_full_v - l.u_zero_v
                    ),
                    None => format!("{pw:.15e}/V({c},{r})"),
                };
                writeln!(s, "B{i} {c} {r} I={expr}").unwrap();
            }
            TrainState::VoltageLimited => {
                clamps.entry((c, r)).or_insert((i, t.max_voltage_v));
            }
            TrainState::Blocked | TrainState::Unsupplied => {}
        }
    }
    for ((c, r), (i, u)) in &clamps {
        writeln!(s, "Vc{i} {c} {r} {u:.15e}").unwrap();
    }
    for (name, v) in &seen_nodeset {
        writeln!(s, ".nodeset v({name})={v:.12e}").unwrap();
    }
    writeln!(s, ".options reltol=1e-7 vntol=1e-7 abstol=1e-9 itl1=500").unwrap();
    s.push_str(".control\nset numdgt=12\nop\n");
    let mut lets = String::new();
    for (i, t) in case.trains.iter().enumerate() {
        let p = nodes.index(t.at);
        writeln!(lets, "let t{i} = v({})-v({})", nodes.contact(p), nodes.ret(p)).unwrap();
    }
    for (j, sub) in case.subs.iter().enumerate() {
        let p = nodes.index(sub.at);
        writeln!(lets, "let s{j} = v({})-v({})", nodes.contact(p), nodes.ret(p)).unwrap();
        probes.push(format!("s{j}"));
    }
    for (_, (i, _)) in clamps.iter() {
        writeln!(lets, "let k{i} = i(Vc{i})").unwrap();
        probes.push(format!("k{i}"));
    }
    s.push_str(&lets);
    for p in &probes {
        writeln!(s, "print {p}").unwrap();
    }
    s.push_str(".endc\n.end\n");
    (s, probes)
}

#[test]
fn random_networks_agree_with_ngspice() {
    if !ngspice_required() {
        return;
    }
    let mut rng = Rng(0x5EED_2024);
    let mut compared = 0;
    let mut counts = Counts::default();
    let mut case_no = 0;
    while compared < 220 {
        case_no += 1;
        assert!(case_no < 2000, "too many unsolvable cases");
        let mut case = random_case(&mut rng);
        let mut net = SupplyNetwork::new(&case.conductors, &case.links, &case.subs).unwrap();
        let Some(sol) = solve_halving(&mut net, &mut case.trains, case_no) else { continue };
        // Energy balance: substations' output = vehicles' line power + losses.
        let out: f64 = sol.substations.iter().map(|s| s.power_w).sum();
        let line: f64 = sol.trains.iter().map(|t| t.line_power_w).sum();
        let scale: f64 = sol.substations.iter().map(|s| s.power_w.abs()).sum::<f64>() + sol.losses_w() + 1.0;
        assert!((out - line - sol.losses_w()).abs() <= 1e-9 * scale, "case {case_no}: energy balance");
        assert_node_balance(&case, &net, &sol, case_no);
        check_against_ngspice(&case, &net, &sol, case_no, &mut counts, false);
        compared += 1;
    }
    let Counts { limited, blocked, clamped } = counts;
    eprintln!(
        "{compared} cases compared ({clamped} voltage-limited, {blocked} blocked, {limited} traction-limited vehicles)"
    );
    assert!(clamped > 20 && limited > 5, "the random cases should exercise the limits");
}

/// Limits the compared cases reached.
#[derive(Default)]
struct Counts {
    limited: u32,
    blocked: u32,
    clamped: u32,
}

/// Solves case `case` by ngspice with railwatt's pieces and checks every voltage to 0.01 V
/// and that the ngspice state lies in the pieces railwatt chose.
/// Returns false, comparing nothing, where `may_step` and ngspice did not converge from
/// railwatt's state (it stepped to some equilibrium of its own choosing; the ordinary
/// cases compare whatever it found).
fn check_against_ngspice(
    case: &Case,
    net: &SupplyNetwork,
    sol: &Solution,
    case_no: usize,
    counts: &mut Counts,
    may_step: bool,
) -> bool {
    let (text, _) = netlist(case, net, sol);
    // Each test its own file names: they run side by side in one process.
    let set = if may_step { "ideal" } else { "case" };
    let vals = run_ngspice(&text, &format!("{set}{case_no}"));
    if may_step && vals["stepped"] == 1.0 {
        return false;
    }
    let dump = std::env::temp_dir().join(format!("railwatt-ngspice-{}/{set}{case_no}.txt", std::process::id()));
    std::fs::write(&dump, format!("{case:#?}\n{sol:#?}")).unwrap();
    check_trains(case, sol, &vals, case_no, counts);
    check_substations(case, sol, &vals, case_no);
    check_clamps(case, sol, &vals, case_no);
    true
}

/// Every vehicle's voltage to 0.01 V, and the ngspice state in the piece railwatt chose.
fn check_trains(case: &Case, sol: &Solution, vals: &HashMap<String, f64>, case_no: usize, counts: &mut Counts) {
    let get =
        |name: &str| -> f64 { *vals.get(name).unwrap_or_else(|| panic!("case {case_no}: ngspice printed no {name}")) };
    for (i, t) in sol.trains.iter().enumerate() {
        let tl = &case.trains[i];
        match t.state {
            TrainState::Unsupplied => {
                assert_eq!(t.voltage_v, 0.0);
                continue;
            }
            TrainState::Blocked => {
                counts.blocked += 1;
                assert!(
                    get(&format!("t{i}")) >= tl.max_voltage_v - 1e-6,
                    "case {case_no}: train {i} blocked below its limit"
                );
            }
            TrainState::VoltageLimited => counts.clamped += 1,
            TrainState::TractionLimited => counts.limited += 1,
            TrainState::Normal => {}
        }
        let u = get(&format!("t{i}"));
        assert!(
            (u - t.voltage_v).abs() < 0.01,
            "case {case_no}: train {i} ({:?}) railwatt {} V, ngspice {u} V",
            t.state,
            t.voltage_v
        );
        if t.state == TrainState::Normal && tl.power_w < 0.0 {
            assert!(
                u <= tl.max_voltage_v + 1e-6,
                "case {case_no}: train {i} above its limit: ngspice {u} V, railwatt {} V, limit {} V",
                t.voltage_v,
                tl.max_voltage_v
            );
        }
    }
}

/// Every substation's voltage to 0.01 V, and the ngspice state in the piece railwatt chose.
fn check_substations(case: &Case, sol: &Solution, vals: &HashMap<String, f64>, case_no: usize) {
    let get =
        |name: &str| -> f64 { *vals.get(name).unwrap_or_else(|| panic!("case {case_no}: ngspice printed no {name}")) };
    for (j, s) in sol.substations.iter().enumerate() {
        let sub = &case.subs[j];
        let u = get(&format!("s{j}"));
        if s.state == SubstationState::OutOfService {
            continue;
        }
        assert!(
            (u - s.voltage_v).abs() < 0.01,
            "case {case_no}: substation {j} railwatt {} V, ngspice {u} V",
            s.voltage_v
        );
        // The ngspice solution lies in the piece railwatt chose.
        let u0 = sub.no_load_voltage_v;
        match s.state {
            SubstationState::Blocked => {
                assert!(u >= u0 - 1e-6, "case {case_no}: blocked substation {j} at {u} V < U0 {u0} V");
                if let Some(inv) = sub.inverter {
                    assert!(u <= inv.voltage_v + 1e-6, "case {case_no}: substation {j} should invert");
                }
            }
            SubstationState::Rectifying => {
                let i = (u0 - u) / sub.internal_ohm;
                assert!(i >= -1e-6 && i <= sub.current_limit_a + 1e-6, "case {case_no}: substation {j} current {i} A");
            }
            SubstationState::Inverting => {
                let inv = sub.inverter.unwrap();
                let i = (inv.voltage_v - u) / inv.resistance_ohm;
                assert!(i <= 1e-6 && i >= -sub.current_limit_a - 1e-6, "case {case_no}: substation {j} current {i} A");
            }
            SubstationState::CurrentLimited => {
                let free = if s.current_a > 0.0 {
                    (u0 - u) / sub.internal_ohm
                } else {
                    (sub.inverter.unwrap().voltage_v - u) / sub.inverter.unwrap().resistance_ohm
                };
                assert!(free.abs() >= sub.current_limit_a - 1e-6, "case {case_no}: substation {j} not at its limit");
            }
            SubstationState::OutOfService => {}
        }
    }
}

/// Vehicles held at their limit inject between nothing and all they regenerate.
fn check_clamps(case: &Case, sol: &Solution, vals: &HashMap<String, f64>, case_no: usize) {
    for (i, t) in sol.trains.iter().enumerate() {
        if t.state != TrainState::VoltageLimited {
            continue;
        }
        if let Some(k) = vals.get(&format!("k{i}")) {
            let p = nodes_power_at(case, sol, i);
            let umax = case.trains[i].max_voltage_v;
            assert!(
                *k <= 1e-6 && -*k <= p / umax + 1e-6,
                "case {case_no}: clamp {i} current {k} A out of [−{}, 0]",
                p / umax
            );
        }
    }
}

/// Total regenerated power of the voltage-limited vehicles sharing vehicle `i`'s node (of
/// the netlist: the clamp's voltage source holds them all).
fn nodes_power_at(case: &Case, sol: &Solution, i: usize) -> f64 {
    let mut nodes = Nodes::new(case);
    let node = |nodes: &mut Nodes, p: Position| {
        let k = nodes.index(p);
        (nodes.contact(k), nodes.ret(k))
    };
    let own = node(&mut nodes, case.trains[i].at);
    let mut sum = 0.0;
    for (t, r) in case.trains.iter().zip(&sol.trains) {
        if r.state == TrainState::VoltageLimited && node(&mut nodes, t.at) == own {
            sum -= t.power_w;
        }
    }
    sum
}

/// A value no resistance of the ordinary cases comes near: zero, vanishing, near-ideal.
fn tiny_ohm(rng: &mut Rng) -> f64 {
    [0.0, 1e-300, 1e-18, 1e-15, 1e-12, 1e-10, 1e-8][rng.int(0, 6)]
}

/// An ordinary random case made near-ideal: conductor sides of vanishing resistance per
/// metre, near-ideal links, very short conductors (linked or not), vehicles 0.1 mm apart.
fn near_ideal_case(rng: &mut Rng) -> Case {
    let mut case = random_case(rng);
    for c in case.conductors.iter_mut() {
        if rng.chance(0.3) {
            c.contact_ohm_per_m = tiny_ohm(rng) * 1e-3;
        } else if rng.chance(0.3) {
            c.return_ohm_per_m = tiny_ohm(rng) * 1e-3;
        }
    }
    for l in case.links.iter_mut() {
        if rng.chance(0.5) {
            l.contact_ohm = tiny_ohm(rng);
        }
        if rng.chance(0.5) {
            l.return_ohm = tiny_ohm(rng);
        }
    }
    for _ in 0..rng.int(0, 2) {
        let k = case.conductors.len();
        let length_m = [2e-6, 1e-5, 1e-3, 0.3][rng.int(0, 3)];
        case.conductors.push(Conductor { length_m, contact_ohm_per_m: 0.131e-3, return_ohm_per_m: 0.018e-3 });
        if rng.chance(0.7) {
            let to = case.trains[rng.int(0, case.trains.len() - 1)].at;
            case.links.push(Link {
                from: Position::new(k, 0.0),
                to,
                contact_ohm: tiny_ohm(rng),
                return_ohm: tiny_ohm(rng),
            });
        }
        if rng.chance(0.5) {
            case.trains.push(TrainLoad::new(Position::new(k, length_m), rng.range(1e4, 3e5)));
        }
    }
    let n = case.trains.len();
    for i in 0..n {
        if rng.chance(0.3) {
            let mut t = case.trains[i];
            let len = case.conductors[t.at.conductor].length_m;
            t.at.offset_m = if t.at.offset_m + 1e-4 <= len { t.at.offset_m + 1e-4 } else { t.at.offset_m - 1e-4 };
            t.at.offset_m = t.at.offset_m.clamp(0.0, len);
            case.trains.push(t);
        }
    }
    case
}

#[test]
fn near_ideal_networks_balance_and_agree_with_ngspice() {
    // Fuzzing found answers "converged" with the substations giving nothing to trains
    // drawing hundreds of amperes wherever a resistance was tiny. Every answer must keep
    // Kirchhoff's laws (the currents into and out of the line, and the powers, to the
    // documented tolerance) and agree with ngspice, which sees every resistance up to
    // 1 µOhm as a short.
    if !ngspice_required() {
        return;
    }
    let mut rng = Rng(0x1DEA_1001);
    let mut counts = Counts::default();
    let (mut solved, mut compared, mut case_no) = (0, 0, 0);
    while solved < 150 {
        case_no += 1;
        assert!(case_no < 2000, "too many unsolvable cases");
        let mut case = near_ideal_case(&mut rng);
        let mut net = SupplyNetwork::new(&case.conductors, &case.links, &case.subs).unwrap();
        // Never an answer that does not balance, nor another failure.
        let Some(sol) = solve_halving(&mut net, &mut case.trains, case_no) else { continue };
        assert_kirchhoff(&sol, case_no);
        assert_node_balance(&case, &net, &sol, case_no);
        solved += 1;
        compared += check_against_ngspice(&case, &net, &sol, case_no, &mut counts, true) as u32;
    }
    eprintln!("{solved} near-ideal cases balanced, {compared} of them compared with ngspice");
    assert!(compared * 10 >= solved * 9, "ngspice should solve most near-ideal cases from railwatt's state");
}

/// The substations' currents into the line equal the vehicles' currents, and their power
/// into the line the vehicles' line power plus the losses, to the documented tolerance;
/// every figure finite.
fn assert_kirchhoff(sol: &Solution, case_no: usize) {
    let fed: f64 = sol.substations.iter().map(|s| s.current_a).sum();
    let drawn: f64 = sol.trains.iter().map(|t| t.current_a).sum();
    let scale_a: f64 = sol.substations.iter().map(|s| s.current_a.abs()).sum::<f64>()
        + sol.trains.iter().map(|t| t.current_a.abs()).sum::<f64>();
    assert!((fed - drawn).abs() <= BALANCE_TOLERANCE * scale_a + 1e-6, "case {case_no}: {fed} A fed, {drawn} A drawn");
    let into: f64 = sol.substations.iter().map(|s| s.voltage_v * s.current_a).sum();
    let line: f64 = sol.trains.iter().map(|t| t.line_power_w).sum();
    let scale_w = sol.substations.iter().map(|s| (s.voltage_v * s.current_a).abs()).sum::<f64>()
        + sol.trains.iter().map(|t| t.line_power_w.abs()).sum::<f64>()
        + sol.conductor_loss_w;
    let off = into - line - sol.conductor_loss_w;
    assert!(off.abs() <= BALANCE_TOLERANCE * scale_w + 1e-3, "case {case_no}: power off by {off} W");
    assert!(sol.losses_w().is_finite() && sol.trains.iter().all(|t| t.voltage_v.is_finite()));
}

/// Kirchhoff at every node of the netlist, from railwatt's potentials (at every point) and
/// element currents: the currents through the resistances the potentials give, and the
/// substations' and vehicles' own, sum to nothing, to the documented tolerance of what
/// meets there.
fn assert_node_balance(case: &Case, net: &SupplyNetwork, sol: &Solution, case_no: usize) {
    let mut nodes = Nodes::new(case);
    let mut sum: HashMap<String, (f64, f64)> = HashMap::new();
    let mut add = |node: String, i: f64| {
        let e = sum.entry(node).or_insert((0.0, 0.0));
        e.0 += i;
        e.1 += i.abs();
    };
    let pot = |p: Position| net.potential_at(p);
    for (k, c) in case.conductors.iter().enumerate() {
        let pts = nodes.points[k].clone();
        for i in 0..pts.len() - 1 {
            let (a, b) = (nodes.base[k] / 2 + i, nodes.base[k] / 2 + i + 1);
            let (va, vb) = (pot(Position::new(k, pts[i])), pot(Position::new(k, pts[i + 1])));
            let (rc, rr) = segment_ohm(c, pts[i + 1] - pts[i]);
            if rc > SHORT_OHM {
                add(nodes.contact(a), (va.0 - vb.0) / rc);
                add(nodes.contact(b), (vb.0 - va.0) / rc);
            }
            if rr > SHORT_OHM {
                add(nodes.ret(a), (va.1 - vb.1) / rr);
                add(nodes.ret(b), (vb.1 - va.1) / rr);
            }
        }
    }
    for l in &case.links {
        let (a, b) = (nodes.index(l.from), nodes.index(l.to));
        let (va, vb) = (pot(l.from), pot(l.to));
        if l.contact_ohm > SHORT_OHM {
            add(nodes.contact(a), (va.0 - vb.0) / l.contact_ohm);
            add(nodes.contact(b), (vb.0 - va.0) / l.contact_ohm);
        }
        if l.return_ohm > SHORT_OHM {
            add(nodes.ret(a), (va.1 - vb.1) / l.return_ohm);
            add(nodes.ret(b), (vb.1 - va.1) / l.return_ohm);
        }
    }
    for (s, r) in case.subs.iter().zip(&sol.substations) {
        let p = nodes.index(s.at);
        add(nodes.contact(p), -r.current_a);
        add(nodes.ret(p), r.current_a);
    }
    for (t, r) in case.trains.iter().zip(&sol.trains) {
        let p = nodes.index(t.at);
        add(nodes.contact(p), r.current_a);
        add(nodes.ret(p), -r.current_a);
    }
    for (node, (i, scale)) in sum {
        assert!(
            i.abs() <= BALANCE_TOLERANCE * scale + 1e-6,
            "case {case_no}: {i} A left over at node {node} (of {scale} A)"
        );
    }
}
