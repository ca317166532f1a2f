//! Random networks with leaky returns solved by railwatt (exact two-ports of the leaky
//! line, no nodes added) and by ngspice with the leakage as a ladder of 1 m sections
//! (series resistance, shunts to earth at the section ends): the pantograph voltages, rail
//! potentials and substation, earthing and limiter currents must agree to 0.01 V and 0.01 A.
//!
//! Substations' earthing (earthed, drainage diode), voltage limiters, return bonds and
//! contact-only joints are drawn at random. The piecewise devices use the piece railwatt
//! found, and the test checks that ngspice's solution lies in it (a blocked diode sees no
//! more than its threshold, a blocked limiter less than its), so a wrong state cannot pass.
//!
//! ngspice must be installed; set RAILWATT_SKIP_NGSPICE=1 to skip where it cannot be.

use std::collections::HashMap;
use std::fmt::Write as _;

use railwatt_core::supply::{
    Conductor, Earth, Earthing, Link, Position, Solution, Substation, SubstationState, SupplyNetwork, TrainLoad,
    TrainState, VoltageLimiter,
};

#[path = "common/spice.rs"]
mod spice;
use spice::{ngspice_required, random_conductors, run_ngspice, solve_halving, Rng};

/// Length of a ladder section (m).
const SECTION_M: f64 = 1.0;

#[derive(Debug, Clone)]
struct Case {
    conductors: Vec<Conductor>,
    leak_s_per_m: Vec<f64>,
    links: Vec<Link>,
    subs: Vec<Substation>,
    earthing: Vec<Earthing>,
    limiters: Vec<VoltageLimiter>,
    trains: Vec<TrainLoad>,
}

fn random_case(rng: &mut Rng) -> Case {
    let nc = rng.int(1, 3);
    let conductors = random_conductors(rng, nc, (400.0, 2500.0), (0.03, 0.12), (0.01, 0.05));
    // From slab track to embedded street track (S/km), per conductor.
    let leak_s_per_m = (0..nc).map(|_| rng.range(0.02, 3.0) * 1e-3).collect();
    let pos = |rng: &mut Rng| {
        let k = rng.int(0, nc - 1);
        Position::new(k, rng.range(0.0, conductors[k].length_m).round())
    };
    let mut links = Vec::new();
    for (k, c) in conductors.iter().enumerate().take(nc - 1) {
        let (from, to) = (Position::new(k, c.length_m), Position::new(k + 1, 0.0));
        let r = || 0.001 + 0.02 * (k as f64 + 1.0);
        links.push(match rng.int(0, 2) {
            0 => Link { from, to, contact_ohm: r(), return_ohm: r() },
            // A return bond: the rails joined, the contact lines not.
            1 => Link { from, to, contact_ohm: f64::INFINITY, return_ohm: r() },
            // An insulated rail joint: the contact line continues, the return does not.
            _ => Link { from, to, contact_ohm: r(), return_ohm: f64::INFINITY },
        });
    }
    let mut subs = Vec::new();
    let mut earthing = Vec::new();
    for _ in 0..rng.int(1, 3) {
        subs.push(Substation::diode(pos(rng), rng.range(750.0, 850.0), rng.range(0.02, 0.08)));
        earthing.push(match rng.int(0, 2) {
            0 => Earthing::Floating,
            1 => Earthing::Earthed { ohm: rng.range(0.05, 1.0) },
            _ => Earthing::Diode { threshold_v: rng.range(0.0, 10.0), ohm: rng.range(0.05, 0.5) },
        });
    }
    let limiters = (0..rng.int(0, 2))
        .map(|_| VoltageLimiter { at: pos(rng), threshold_v: rng.range(2.0, 20.0), ohm: rng.range(0.005, 0.1) })
        .collect();
    let trains = (0..rng.int(1, 8))
        .map(|_| {
            let power = if rng.chance(0.75) { rng.range(0.0, 900e3) } else { -rng.range(0.0, 400e3) };
            TrainLoad::new(pos(rng), power)
        })
        .collect();
    Case { conductors, leak_s_per_m, links, subs, earthing, limiters, trains }
}

/// Per conductor, its key points (ends, link ends, substations, limiters, vehicles), sorted.
fn key_points(case: &Case) -> Vec<Vec<f64>> {
    let mut pts: Vec<Vec<f64>> = case.conductors.iter().map(|c| vec![0.0, c.length_m]).collect();
    let mut add = |p: Position| pts[p.conductor].push(p.offset_m);
    case.links.iter().for_each(|l| {
        add(l.from);
        add(l.to)
    });
    case.subs.iter().for_each(|s| add(s.at));
    case.limiters.iter().for_each(|l| add(l.at));
    case.trains.iter().for_each(|t| add(t.at));
    for p in &mut pts {
        p.sort_by(f64::total_cmp);
        p.dedup_by(|a, b| (*a - *b).abs() < 1e-6);
    }
    pts
}

/// Node names of the key point nearest to `p`.
fn nodes_at(pts: &[Vec<f64>], p: Position) -> (String, String) {
    let i = (0..pts[p.conductor].len())
        .min_by(|&a, &b| (pts[p.conductor][a] - p.offset_m).abs().total_cmp(&(pts[p.conductor][b] - p.offset_m).abs()))
        .unwrap();
    (format!("c{}_{i}", p.conductor), format!("r{}_{i}_0", p.conductor))
}

fn netlist(case: &Case, net: &SupplyNetwork, sol: &Solution) -> (String, Vec<String>) {
    let pts = key_points(case);
    let mut s = String::from("railwatt leaky return\n");
    let mut nodeset: Vec<(String, f64)> = Vec::new();
    let mut el = 0;
    for (k, c) in case.conductors.iter().enumerate() {
        let g = case.leak_s_per_m[k];
        for (i, &x) in pts[k].iter().enumerate() {
            let (vc, vr) = net.potential_at(Position::new(k, x));
            nodeset.push((format!("c{k}_{i}"), vc));
            // A contact line no substation feeds floats: a teraohm to earth keeps the
            // matrix regular (1 nA at 1000 V).
            writeln!(s, "Rpin{k}_{i} c{k}_{i} 0 1e12").unwrap();
            nodeset.push((format!("r{k}_{i}_0"), vr));
            if i + 1 == pts[k].len() {
                continue;
            }
            let len = pts[k][i + 1] - x;
            el += 1;
            writeln!(s, "R{el} c{k}_{i} c{k}_{} {:.15e}", i + 1, c.contact_ohm_per_m * len).unwrap();
            // The return as a ladder: n sections of h metres, each with half its shunt at
            // either end.
            let n = ((len / SECTION_M).round() as usize).max(1);
            let h = len / n as f64;
            for j in 0..n {
                let a = format!("r{k}_{i}_{j}");
                let b = if j + 1 == n { format!("r{k}_{}_0", i + 1) } else { format!("r{k}_{i}_{}", j + 1) };
                el += 1;
                writeln!(s, "R{el} {a} {b} {:.15e}", c.return_ohm_per_m * h).unwrap();
                for node in [&a, &b] {
                    el += 1;
                    writeln!(s, "R{el} {node} 0 {:.15e}", 2.0 / (g * h)).unwrap();
                }
                if j + 1 < n {
                    nodeset.push((b, net.potential_at(Position::new(k, x + (j + 1) as f64 * h)).1));
                }
            }
        }
    }
    for l in &case.links {
        let ((ca, ra), (cb, rb)) = (nodes_at(&pts, l.from), nodes_at(&pts, l.to));
        for (ohm, a, b) in [(l.contact_ohm, ca, cb), (l.return_ohm, ra, rb)] {
            if ohm.is_finite() {
                el += 1;
                writeln!(s, "R{el} {a} {b} {ohm:.15e}").unwrap();
            }
        }
    }
    let mut probes = Vec::new();
    let mut lets = String::new();
    for (j, sub) in case.subs.iter().enumerate() {
        let (c, r) = nodes_at(&pts, sub.at);
        if sol.substations[j].state == SubstationState::Rectifying {
            writeln!(s, "Vs{j} s{j} {r} {:.15e}\nRs{j} s{j} {c} {:.15e}", sub.no_load_voltage_v, sub.internal_ohm)
                .unwrap();
            writeln!(lets, "let is{j} = -i(Vs{j})").unwrap();
            probes.push(format!("is{j}"));
        }
        match case.earthing[j] {
            Earthing::Floating => {}
            Earthing::Earthed { ohm } => {
                writeln!(s, "Ve{j} {r} e{j} 0\nRe{j} e{j} 0 {ohm:.15e}").unwrap();
                writeln!(lets, "let ie{j} = i(Ve{j})").unwrap();
                probes.push(format!("ie{j}"));
            }
            Earthing::Diode { threshold_v, ohm } => {
                if sol.substations[j].earthing_current_a != 0.0 {
                    // Conducting: from earth through the threshold and the resistance.
                    writeln!(s, "Ve{j} {r} e{j} 0\nRe{j} e{j} d{j} {ohm:.15e}\nVd{j} d{j} 0 {:.15e}", -threshold_v)
                        .unwrap();
                    writeln!(lets, "let ie{j} = i(Ve{j})").unwrap();
                    probes.push(format!("ie{j}"));
                }
            }
        }
        writeln!(lets, "let vr{j} = v({r})").unwrap();
        probes.push(format!("vr{j}"));
    }
    for (m, lim) in case.limiters.iter().enumerate() {
        let (_, r) = nodes_at(&pts, lim.at);
        let i = sol.limiters[m].current_a;
        if i != 0.0 {
            let th = lim.threshold_v * i.signum();
            writeln!(s, "Vl{m} {r} l{m} 0\nRl{m} l{m} m{m} {:.15e}\nVm{m} m{m} 0 {th:.15e}", lim.ohm).unwrap();
            writeln!(lets, "let il{m} = i(Vl{m})").unwrap();
            probes.push(format!("il{m}"));
        }
        writeln!(lets, "let vl{m} = v({r})").unwrap();
        probes.push(format!("vl{m}"));
    }
    for (i, t) in case.trains.iter().enumerate() {
        let (c, r) = nodes_at(&pts, t.at);
        if sol.trains[i].state != TrainState::Unsupplied {
            writeln!(s, "B{i} {c} {r} I={:.15e}/V({c},{r})", t.power_w).unwrap();
        }
        writeln!(lets, "let t{i} = v({c})-v({r})\nlet vt{i} = v({r})").unwrap();
        probes.push(format!("t{i}"));
        probes.push(format!("vt{i}"));
    }
    for (name, v) in &nodeset {
        writeln!(s, ".nodeset v({name})={v:.12e}").unwrap();
    }
    writeln!(s, ".options reltol=1e-8 vntol=1e-8 abstol=1e-10 itl1=500").unwrap();
    s.push_str(".control\nset numdgt=12\nop\n");
    s.push_str(&lets);
    for p in &probes {
        writeln!(s, "print {p}").unwrap();
    }
    s.push_str(".endc\n.end\n");
    (s, probes)
}

#[test]
fn leaky_networks_agree_with_an_ngspice_ladder() {
    if !ngspice_required() {
        return;
    }
    let mut rng = Rng(0xEA27_1501);
    let (mut worst_v, mut worst_a) = (0.0f64, 0.0f64);
    let (mut compared, mut draining, mut limiting) = (0, 0, 0);
    for case_no in 0..40 {
        let mut case = random_case(&mut rng);
        let earth = Earth {
            return_s_per_m: case.leak_s_per_m.clone(),
            earthing: case.earthing.clone(),
            limiters: case.limiters.clone(),
        };
        let mut net = SupplyNetwork::with_earth(&case.conductors, &case.links, &case.subs, &earth).unwrap();
        let Some(sol) = solve_halving(&mut net, &mut case.trains, case_no) else { continue };
        let (text, probes) = netlist(&case, &net, &sol);
        let vals: HashMap<String, f64> = run_ngspice(&text, &format!("earth{case_no}"));
        let get = |p: &str| *vals.get(p).unwrap_or_else(|| panic!("case {case_no}: no {p} from ngspice"));
        let mut volts = |got: f64, p: &str| {
            let want = get(p);
            worst_v = worst_v.max((got - want).abs());
            assert!((got - want).abs() < 0.01, "case {case_no}: {p} railwatt {got} ngspice {want}");
        };
        for (i, t) in sol.trains.iter().enumerate() {
            if t.state != TrainState::Unsupplied {
                volts(t.voltage_v, &format!("t{i}"));
                volts(t.rail_potential_v, &format!("vt{i}"));
            }
        }
        for (j, s) in sol.substations.iter().enumerate() {
            volts(s.rail_potential_v, &format!("vr{j}"));
        }
        for (m, l) in sol.limiters.iter().enumerate() {
            volts(l.rail_potential_v, &format!("vl{m}"));
        }
        let mut amps = |got: f64, p: &str| {
            let want = get(p);
            worst_a = worst_a.max((got - want).abs());
            assert!((got - want).abs() < 0.01, "case {case_no}: {p} railwatt {got} ngspice {want}");
        };
        for (j, s) in sol.substations.iter().enumerate() {
            if probes.contains(&format!("is{j}")) {
                amps(s.current_a, &format!("is{j}"));
            }
            if probes.contains(&format!("ie{j}")) {
                amps(s.earthing_current_a, &format!("ie{j}"));
            }
            // A blocked drainage diode: ngspice's return must not be below its threshold.
            if let Earthing::Diode { threshold_v, .. } = case.earthing[j] {
                if s.earthing_current_a == 0.0 {
                    assert!(get(&format!("vr{j}")) >= -threshold_v - 1e-6, "case {case_no}: diode {j} should conduct");
                } else {
                    draining += 1;
                }
            }
        }
        for (m, l) in sol.limiters.iter().enumerate() {
            if l.current_a != 0.0 {
                limiting += 1;
                amps(l.current_a, &format!("il{m}"));
            } else {
                let v = get(&format!("vl{m}"));
                assert!(
                    v.abs() <= case.limiters[m].threshold_v + 1e-6,
                    "case {case_no}: limiter {m} should conduct at {v}"
                );
            }
        }
        compared += 1;
    }
    eprintln!(
        "{compared} networks against ngspice ({draining} draining diodes, {limiting} conducting limiters): \
         largest difference {worst_v:.2e} V, {worst_a:.2e} A"
    );
    assert!(
        compared >= 30 && draining > 0 && limiting > 0,
        "{compared} compared, {draining} draining, {limiting} limiting"
    );
}
