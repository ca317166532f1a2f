//! Supply network solver against closed forms and independent scalar solutions.

use railwatt_core::error::{Error, ErrorKind};
use railwatt_core::supply::{
    Conductor, Inverter, Link, Position, Solution, Substation, SubstationState, SupplyNetwork, TractionLimit,
    TrainLoad, TrainState,
};

mod common;
use common::{RC, RI, RR, U0};

fn tram(length_m: f64) -> Conductor {
    Conductor { length_m, contact_ohm_per_m: RC, return_ohm_per_m: RR }
}

fn at(k: usize, x: f64) -> Position {
    Position::new(k, x)
}

/// Substations' output = vehicles' line power + losses, to 1e-9 relative and 1e-7 W: a
/// solve may stop 1e-10 A from balance at a node (a chord step's deepest stop, a thousandth
/// of the tolerance), 1e-7 W at 1 kV.
fn assert_balance(sol: &Solution) {
    let out: f64 = sol.substations.iter().map(|s| s.power_w).sum();
    let line: f64 = sol.trains.iter().map(|t| t.line_power_w).sum();
    let scale = sol.substations.iter().map(|s| s.power_w.abs()).sum::<f64>()
        + sol.trains.iter().map(|t| t.line_power_w.abs()).sum::<f64>()
        + sol.losses_w()
        + 1.0;
    let err = out - line - sol.losses_w();
    assert!(err.abs() <= 1e-9 * scale + 1e-7, "energy balance off by {err} W (scale {scale} W)");
    for t in &sol.trains {
        assert!(t.voltage_v.is_finite() && t.current_a.is_finite() && t.resistor_power_w >= 0.0);
    }
}

/// The high root of a decreasing-through-zero function on [lo, hi] by bisection.
fn bisect(f: impl Fn(f64) -> f64, mut lo: f64, mut hi: f64) -> f64 {
    assert!(f(lo) > 0.0 && f(hi) < 0.0, "bisection bracket [{lo}, {hi}] is not a sign change");
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if f(mid) > 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

#[test]
fn one_vehicle_fed_from_one_end_matches_the_quadratic() {
    let mut net = SupplyNetwork::new(&[tram(3000.0)], &[], &[Substation::diode(at(0, 0.0), U0, RI)]).unwrap();
    for &(x, p) in &[(1200.0, 0.5e6), (300.0, 1.5e6), (2999.0, 0.2e6), (1500.0, 1.0)] {
        let sol = net.solve(&[TrainLoad::new(at(0, x), p)]).unwrap();
        let r = RI + (RC + RR) * x;
        let u = (U0 + (U0 * U0 - 4.0 * p * r).sqrt()) / 2.0;
        let t = sol.trains[0];
        assert!((t.voltage_v - u).abs() < 1e-8, "x={x} P={p}: {} vs {u}", t.voltage_v);
        assert!((t.current_a - p / u).abs() < 1e-8);
        assert!((sol.substations[0].current_a - p / u).abs() < 1e-8);
        assert_balance(sol);
    }
}

#[test]
fn jumps_in_power_from_the_warm_start_land_on_the_quadratic() {
    // Each solve starts from the last one's state (the warm start): a jump in power far
    // from it still lands on the closed form, within what the solve's tolerance allows (it
    // stops below about 2e-7 A of mismatch: 1e-7 A and 1e-10 of the largest current; 3e-8 V
    // through the 0.152 Ω path).
    let mut net = SupplyNetwork::new(&[tram(3000.0)], &[], &[Substation::diode(at(0, 0.0), U0, RI)]).unwrap();
    // 0.152 Ω to the substation: at most U0²/4r = 1.03 MW.
    let x = 800.0;
    let r = RI + (RC + RR) * x;
    for &p in &[0.1e6, 0.6e6, 0.15e6, 0.7e6, 0.9e6, 0.05e6] {
        let sol = net.solve(&[TrainLoad::new(at(0, x), p)]).unwrap();
        let u = (U0 + (U0 * U0 - 4.0 * p * r).sqrt()) / 2.0;
        let t = sol.trains[0];
        assert!((t.voltage_v - u).abs() < 5e-8, "P={p}: {} vs {u}", t.voltage_v);
        let i = sol.substations[0].current_a;
        assert!((i - p / u).abs() < 3e-7, "P={p}: {i} vs {} A", p / u);
        assert_balance(sol);
    }
}

#[test]
fn one_vehicle_fed_from_both_ends_matches_bisection() {
    let len = 4000.0;
    let subs = [Substation::diode(at(0, 0.0), U0, RI), Substation::diode(at(0, len), U0, RI)];
    let mut net = SupplyNetwork::new(&[tram(len)], &[], &subs).unwrap();
    for &(x, p) in &[(2000.0, 0.8e6), (700.0, 1.0e6), (3300.0, 0.7e6), (2000.0, 0.94e6)] {
        let sol = net.solve(&[TrainLoad::new(at(0, x), p)]).unwrap();
        let (r1, r2) = (RI + (RC + RR) * x, RI + (RC + RR) * (len - x));
        let f = |u: f64| (U0 - u) / r1 + (U0 - u) / r2 - p / u;
        let u = bisect(f, U0 / 2.0, U0);
        let t = sol.trains[0];
        assert!((t.voltage_v - u).abs() < 1e-7, "x={x}: {} vs {u}", t.voltage_v);
        assert!((sol.substations[0].current_a - (U0 - u) / r1).abs() < 1e-6);
        assert!((sol.substations[1].current_a - (U0 - u) / r2).abs() < 1e-6);
        assert_balance(sol);
    }
}

#[test]
fn a_diode_blocks_when_the_busbar_is_above_its_no_load_voltage() {
    // 790 V next to the vehicle, 750 V far away: the far rectifier sees more than 750 V.
    let len = 4000.0;
    let subs = [Substation::diode(at(0, 0.0), U0, RI), Substation::diode(at(0, len), 750.0, RI)];
    let mut net = SupplyNetwork::new(&[tram(len)], &[], &subs).unwrap();
    let (x, p) = (300.0, 0.2e6);
    let sol = net.solve(&[TrainLoad::new(at(0, x), p)]).unwrap();
    let (r1, r2) = (RI + (RC + RR) * x, RI + (RC + RR) * (len - x));
    let f = |u: f64| (U0 - u).max(0.0) / r1 + (750.0 - u).max(0.0) / r2 - p / u;
    let u = bisect(f, U0 / 2.0, U0);
    assert!(u > 750.0);
    assert!((sol.trains[0].voltage_v - u).abs() < 1e-7);
    assert_eq!(sol.substations[1].state, SubstationState::Blocked);
    assert_eq!(sol.substations[1].current_a, 0.0);
    assert!(sol.substations[1].voltage_v > 750.0);
    assert_balance(sol);
}

#[test]
fn solvability_limit_is_u0_squared_over_4r() {
    let x = 2500.0;
    let r = RI + (RC + RR) * x;
    let p_max = U0 * U0 / (4.0 * r);
    let mut net = SupplyNetwork::new(&[tram(3000.0)], &[], &[Substation::diode(at(0, 0.0), U0, RI)]).unwrap();
    let below = 0.999 * p_max;
    let sol = net.solve(&[TrainLoad::new(at(0, x), below)]).unwrap();
    let u = (U0 + (U0 * U0 - 4.0 * below * r).sqrt()) / 2.0;
    assert!((sol.trains[0].voltage_v - u).abs() < 1e-6, "{} vs {u}", sol.trains[0].voltage_v);
    assert!(sol.trains[0].voltage_v > U0 / 2.0, "must be the high-voltage root");
    assert_balance(sol);
    let err = Error::from(net.solve(&[TrainLoad::new(at(0, x), 1.001 * p_max)]).unwrap_err());
    assert_eq!(err.kind, ErrorKind::NoSolution);
    assert!(err.message.contains("W"), "{}", err.message);
    assert!(err.message.contains("substation 0"), "{}", err.message);
    // After a failure the solver recovers from the no-load state.
    let sol = net.solve(&[TrainLoad::new(at(0, x), below)]).unwrap();
    assert!((sol.trains[0].voltage_v - u).abs() < 1e-6);
    // From a cold start too.
    let mut cold = SupplyNetwork::new(&[tram(3000.0)], &[], &[Substation::diode(at(0, 0.0), U0, RI)]).unwrap();
    assert_eq!(cold.solve(&[TrainLoad::new(at(0, x), 1.001 * p_max)]).unwrap_err().kind(), ErrorKind::NoSolution);
}

#[test]
fn traction_limitation_makes_an_overload_solvable() {
    let x = 2500.0;
    let r = RI + (RC + RR) * x;
    let p = 1.2 * U0 * U0 / (4.0 * r);
    let lim = TractionLimit::new(600.0, 500.0);
    let mut net = SupplyNetwork::new(&[tram(3000.0)], &[], &[Substation::diode(at(0, 0.0), U0, RI)]).unwrap();
    let train = TrainLoad { traction_limit: Some(lim), ..TrainLoad::new(at(0, x), p) };
    let sol = net.solve(&[train]).unwrap();
    let peff = |u: f64| p * ((u - 500.0) / 100.0).clamp(0.0, 1.0);
    let u = bisect(|u| (U0 - u) / r - peff(u) / u, 500.0 + 1e-9, U0);
    let t = sol.trains[0];
    assert!((t.voltage_v - u).abs() < 1e-7, "{} vs {u}", t.voltage_v);
    assert_eq!(t.state, TrainState::TractionLimited);
    assert!((t.effective_power_w - peff(u)).abs() < 1e-3);
    assert!((t.line_power_w - peff(u)).abs() < 1e-3);
    assert_balance(sol);
    // Without the limitation the same demand has no solution.
    let err = Error::from(net.solve(&[TrainLoad::new(at(0, x), p)]).unwrap_err());
    assert_eq!(err.kind, ErrorKind::NoSolution);
}

#[test]
fn the_limitation_cuts_traction_not_the_auxiliaries_which_trip_below_umin2() {
    // One vehicle 2500 m from the substation asking 1.2 times what the line can carry,
    // 40 kW of it auxiliaries: on the ramp the line gives A + (P − A)(U − 500)/100.
    let x = 2500.0;
    let r = RI + (RC + RR) * x;
    let p = 1.2 * U0 * U0 / (4.0 * r);
    let lim = |aux_w: f64| TractionLimit { unlimited_w: aux_w, ..TractionLimit::new(600.0, 500.0) };
    let mut net = SupplyNetwork::new(&[tram(3000.0)], &[], &[Substation::diode(at(0, 0.0), U0, RI)]).unwrap();
    let aux = 40e3;
    let sol = net.solve(&[TrainLoad { traction_limit: Some(lim(aux)), ..TrainLoad::new(at(0, x), p) }]).unwrap();
    let cap = |u: f64| aux + (p - aux) * ((u - 500.0) / 100.0).clamp(0.0, 1.0);
    let u = bisect(|u| (U0 - u) / r - cap(u) / u, 500.0 + 1e-9, U0);
    let t = sol.trains[0];
    assert!((t.voltage_v - u).abs() < 1e-7, "{} vs {u}", t.voltage_v);
    assert_eq!(t.state, TrainState::TractionLimited);
    assert!((t.line_power_w - cap(u)).abs() < 1e-3 && t.line_power_w > aux);
    assert_balance(sol);
    // Auxiliaries alone beyond the line's capacity: they trip in the 1% below Umin2 (5 V),
    // the line giving A (U − 495)/5 there.
    let aux = 1.1 * U0 * U0 / (4.0 * r);
    let sol =
        net.solve(&[TrainLoad { traction_limit: Some(lim(aux)), ..TrainLoad::new(at(0, x), 2.0 * aux) }]).unwrap();
    let tripping = |u: f64| aux * (u - 495.0) / 5.0;
    let u = bisect(|u| (U0 - u) / r - tripping(u) / u, 495.0 + 1e-9, 500.0 - 1e-9);
    let t = sol.trains[0];
    assert!((t.voltage_v - u).abs() < 1e-7, "{} vs {u}", t.voltage_v);
    assert!((t.line_power_w - tripping(u)).abs() < 1e-3, "{} W", t.line_power_w);
    assert_balance(sol);
}

#[test]
fn the_second_solve_keeps_the_cap_of_the_demand() {
    // The second solve of a step gives a vehicle the line power its motion, reduced by the
    // limitation, really drew, under the cap of its demand (`full_power_w`).
    let x = 2500.0;
    let r = RI + (RC + RR) * x;
    let mut net = SupplyNetwork::new(&[tram(3000.0)], &[], &[Substation::diode(at(0, 0.0), U0, RI)]).unwrap();
    let limited = |p: f64, aux_w: f64, full: Option<f64>| TrainLoad {
        traction_limit: Some(TractionLimit {
            unlimited_w: aux_w,
            full_power_w: full,
            ..TractionLimit::new(600.0, 500.0)
        }),
        ..TrainLoad::new(at(0, x), p)
    };
    // Drawing less than it was given: exactly what it drew, at a higher voltage, and still
    // limited (below its demand).
    let demand = 1.6 * U0 * U0 / (4.0 * r);
    let first = net.solve(&[limited(demand, 0.0, None)]).unwrap().trains[0];
    let drawn = 0.9 * first.line_power_w;
    let sol = net.solve(&[limited(drawn, 0.0, Some(demand))]).unwrap();
    let u = (U0 + (U0 * U0 - 4.0 * drawn * r).sqrt()) / 2.0;
    let t = sol.trains[0];
    assert!((t.voltage_v - u).abs() < 1e-7 && t.voltage_v > first.voltage_v, "{} vs {u}", t.voltage_v);
    assert!((t.line_power_w - drawn).abs() < 1e-3, "{} W vs {drawn} W", t.line_power_w);
    assert_eq!(t.state, TrainState::TractionLimited, "it is still held below its demand");
    assert_balance(sol);
    // Auxiliaries beyond the line: the first solve finds them tripping below Umin2, the
    // motion keeps them in full (it draws them in full). Under the cap the second solve
    // returns to the first state; as a constant power they have no state at all.
    let aux = 1.1 * U0 * U0 / (4.0 * r);
    let first = net.solve(&[limited(2.0 * aux, aux, None)]).unwrap().trains[0];
    assert!(first.voltage_v < 500.0 && first.line_power_w < aux);
    let t = net.solve(&[limited(aux, aux, Some(2.0 * aux))]).unwrap().trains[0];
    assert!((t.voltage_v - first.voltage_v).abs() < 1e-7, "{} vs {}", t.voltage_v, first.voltage_v);
    assert!((t.line_power_w - first.line_power_w).abs() < 1e-3);
    assert_eq!(net.solve(&[TrainLoad::new(at(0, x), aux)]).unwrap_err().kind(), ErrorKind::NoSolution);
}

#[test]
fn vehicles_at_one_node_with_different_limits_hold_them_in_turn() {
    // Two vehicles braking at one point, limits 900 V and 920 V, 300 kW each; a 200 kW one
    // 1000 m away, the diode substation blocked. The first cannot hold 900 V (the line
    // would rise beyond it even with all it regenerates burnt): it burns everything, and
    // the second holds 920 V, giving what the third and the line take.
    let mut net = SupplyNetwork::new(&[tram(3000.0)], &[], &[Substation::diode(at(0, 0.0), U0, RI)]).unwrap();
    let braking = |limit: f64| TrainLoad { max_voltage_v: limit, ..TrainLoad::new(at(0, 500.0), -3e5) };
    let (p, r) = (2e5, (RC + RR) * 1000.0);
    let sol = net.solve(&[braking(900.0), braking(920.0), TrainLoad::new(at(0, 1500.0), p)]).unwrap();
    let u = (920.0 + (920.0 * 920.0 - 4.0 * p * r).sqrt()) / 2.0;
    let (a, b, c) = (sol.trains[0], sol.trains[1], sol.trains[2]);
    assert_eq!(a.state, TrainState::Blocked);
    assert!((a.resistor_power_w - 3e5).abs() < 1e-6 && a.current_a == 0.0);
    assert_eq!(b.state, TrainState::VoltageLimited);
    assert!((b.voltage_v - 920.0).abs() < 1e-9, "{} V", b.voltage_v);
    assert!((c.voltage_v - u).abs() < 1e-7, "{} vs {u}", c.voltage_v);
    assert!((b.current_a + p / u).abs() < 1e-7, "{} A", b.current_a);
    assert!((b.resistor_power_w - (3e5 - 920.0 * p / u)).abs() < 1e-3);
    assert_eq!(sol.substations[0].state, SubstationState::Blocked);
    assert_balance(sol);
}

#[test]
fn regeneration_into_a_blocked_diode_goes_to_another_vehicle_and_the_resistor() {
    // Regenerating vehicle at 2000 m holds 900 V; a motoring one at 2500 m takes part of it.
    let mut net = SupplyNetwork::new(&[tram(3000.0)], &[], &[Substation::diode(at(0, 0.0), U0, RI)]).unwrap();
    let regen = TrainLoad { max_voltage_v: 900.0, ..TrainLoad::new(at(0, 2000.0), -1.0e6) };
    let motor = TrainLoad::new(at(0, 2500.0), 0.5e6);
    let sol = net.solve(&[regen, motor]).unwrap();
    let r = (RC + RR) * 500.0;
    let u_motor = (900.0 + (900.0f64 * 900.0 - 4.0 * 0.5e6 * r).sqrt()) / 2.0;
    let (a, b) = (sol.trains[0], sol.trains[1]);
    assert_eq!(a.state, TrainState::VoltageLimited);
    assert!((a.voltage_v - 900.0).abs() < 1e-9);
    assert!((b.voltage_v - u_motor).abs() < 1e-7, "{} vs {u_motor}", b.voltage_v);
    assert_eq!(sol.substations[0].state, SubstationState::Blocked);
    assert_eq!(sol.substations[0].current_a, 0.0);
    // Everything regenerated goes to the other vehicle, the line losses or the resistor.
    let i = 0.5e6 / u_motor;
    let loss = i * i * r;
    assert!((sol.conductor_loss_w - loss).abs() < 1e-6 * loss);
    assert!((a.resistor_power_w - (1.0e6 - 0.5e6 - loss)).abs() < 1e-3, "{}", a.resistor_power_w);
    assert!((a.line_power_w + 0.5e6 + loss).abs() < 1e-3);
    assert_balance(sol);
}

#[test]
fn every_substation_blocked_with_a_lone_limited_regenerating_vehicle() {
    let subs = [Substation::diode(at(0, 0.0), U0, RI), Substation::diode(at(0, 3000.0), U0, RI)];
    let mut net = SupplyNetwork::new(&[tram(3000.0)], &[], &subs).unwrap();
    let regen = TrainLoad { max_voltage_v: 900.0, ..TrainLoad::new(at(0, 1000.0), -0.8e6) };
    let sol = net.solve(&[regen]).unwrap();
    let t = sol.trains[0];
    assert_eq!(t.state, TrainState::VoltageLimited);
    assert!((t.voltage_v - 900.0).abs() < 1e-9);
    assert!(t.current_a.abs() < 1e-9);
    assert!((t.resistor_power_w - 0.8e6).abs() < 1e-6);
    for s in &sol.substations {
        assert_eq!(s.state, SubstationState::Blocked);
        assert!((s.voltage_v - 900.0).abs() < 1e-9);
    }
    assert_balance(sol);
    // Without a voltage limit the energy has nowhere to go.
    let err = Error::from(net.solve(&[TrainLoad::new(at(0, 1000.0), -0.8e6)]).unwrap_err());
    assert_eq!(err.kind, ErrorKind::NoSolution);
    assert!(err.message.contains("cannot be absorbed"), "{}", err.message);
}

#[test]
fn a_reversible_substation_takes_regenerated_energy_back() {
    let x = 1000.0;
    let r = RI + (RC + RR) * x;
    let mut net = SupplyNetwork::new(&[tram(3000.0)], &[], &[Substation::reversible(at(0, 0.0), U0, RI)]).unwrap();
    // Light braking: U² − U0 U − |P| R = 0, below the limit.
    let p = 0.3e6;
    let t = TrainLoad { max_voltage_v: 900.0, ..TrainLoad::new(at(0, x), -p) };
    let sol = net.solve(&[t]).unwrap();
    let u = (U0 + (U0 * U0 + 4.0 * p * r).sqrt()) / 2.0;
    assert!(u < 900.0);
    assert!((sol.trains[0].voltage_v - u).abs() < 1e-7);
    assert_eq!(sol.substations[0].state, SubstationState::Inverting);
    assert!((sol.substations[0].current_a + p / u).abs() < 1e-7);
    assert!(sol.substations[0].power_w < 0.0);
    assert_balance(sol);
    // Heavy braking: held at 900 V, the substation takes (900 − U0)/R, the rest is burnt.
    let p = 1.0e6;
    let t = TrainLoad { max_voltage_v: 900.0, ..TrainLoad::new(at(0, x), -p) };
    let sol = net.solve(&[t]).unwrap();
    let i = (900.0 - U0) / r;
    let tr = sol.trains[0];
    assert_eq!(tr.state, TrainState::VoltageLimited);
    assert!((tr.voltage_v - 900.0).abs() < 1e-9);
    assert!((tr.current_a + i).abs() < 1e-7, "{} vs {}", tr.current_a, -i);
    assert!((tr.resistor_power_w - (p - 900.0 * i)).abs() < 1e-4);
    assert!((sol.substations[0].current_a + i).abs() < 1e-7);
    assert_balance(sol);
}

#[test]
fn separate_inverter_set_point_gives_a_dead_band() {
    let x = 1000.0;
    let r = RI + (RC + RR) * x;
    let sub = Substation {
        inverter: Some(Inverter { voltage_v: 820.0, resistance_ohm: 0.05 }),
        ..Substation::diode(at(0, 0.0), U0, RI)
    };
    let mut net = SupplyNetwork::new(&[tram(3000.0)], &[], &[sub]).unwrap();
    let p = 0.3e6;
    let sol = net.solve(&[TrainLoad::new(at(0, x), -p)]).unwrap();
    let rl = (RC + RR) * x;
    let r_inv = 0.05 + rl;
    let u = (820.0 + (820.0f64 * 820.0 + 4.0 * p * r_inv).sqrt()) / 2.0;
    assert!((sol.trains[0].voltage_v - u).abs() < 1e-7, "{} vs {u}", sol.trains[0].voltage_v);
    assert!((sol.substations[0].current_a + p / u).abs() < 1e-7);
    assert_balance(sol);
    // A vehicle drawing a little: the rectifier with its own Ri.
    let sol = net.solve(&[TrainLoad::new(at(0, x), 0.1e6)]).unwrap();
    let u = (U0 + (U0 * U0 - 4.0 * 0.1e6 * r).sqrt()) / 2.0;
    assert!((sol.trains[0].voltage_v - u).abs() < 1e-7);
}

#[test]
fn current_limit_shares_the_load_with_the_other_substation() {
    let len = 4000.0;
    let i_max = 520.0;
    let s1 = Substation { current_limit_a: i_max, ..Substation::diode(at(0, 0.0), U0, RI) };
    let s2 = Substation::diode(at(0, len), U0, RI);
    let mut net = SupplyNetwork::new(&[tram(len)], &[], &[s1, s2]).unwrap();
    let (x, p) = (1500.0, 0.6e6);
    let sol = net.solve(&[TrainLoad::new(at(0, x), p)]).unwrap();
    let (r1, r2) = (RI + (RC + RR) * x, RI + (RC + RR) * (len - x));
    let f = |u: f64| ((U0 - u) / r1).min(i_max) + (U0 - u) / r2 - p / u;
    let u = bisect(f, 500.0, U0);
    assert!((U0 - u) / r1 > i_max, "the limit must bind in this case");
    assert!((sol.trains[0].voltage_v - u).abs() < 1e-7, "{} vs {u}", sol.trains[0].voltage_v);
    assert_eq!(sol.substations[0].state, SubstationState::CurrentLimited);
    assert!((sol.substations[0].current_a - i_max).abs() < 1e-9);
    assert_balance(sol);
}

#[test]
fn a_vehicle_on_an_unfed_conductor_is_unsupplied_not_nan() {
    let mut net =
        SupplyNetwork::new(&[tram(3000.0), tram(2000.0)], &[], &[Substation::diode(at(0, 0.0), U0, RI)]).unwrap();
    assert!(net.is_supplied(0) && !net.is_supplied(1));
    let trains = [
        TrainLoad::new(at(1, 500.0), 0.5e6),
        TrainLoad::new(at(1, 800.0), -0.4e6),
        TrainLoad::new(at(0, 1000.0), 0.4e6),
    ];
    let sol = net.solve(&trains).unwrap();
    for t in &sol.trains[..2] {
        assert_eq!(t.state, TrainState::Unsupplied);
        assert_eq!((t.voltage_v, t.current_a, t.line_power_w), (0.0, 0.0, 0.0));
    }
    assert_eq!(sol.trains[1].resistor_power_w, 0.4e6);
    let r = RI + (RC + RR) * 1000.0;
    let u = (U0 + (U0 * U0 - 4.0 * 0.4e6 * r).sqrt()) / 2.0;
    assert!((sol.trains[2].voltage_v - u).abs() < 1e-8);
    assert_balance(sol);
}

#[test]
fn a_substation_out_of_service_is_ignored() {
    let x = 1200.0;
    let s_off = Substation { in_service: false, ..Substation::diode(at(0, 3000.0), U0, RI) };
    let mut net = SupplyNetwork::new(&[tram(3000.0)], &[], &[Substation::diode(at(0, 0.0), U0, RI), s_off]).unwrap();
    let sol = net.solve(&[TrainLoad::new(at(0, x), 0.5e6)]).unwrap();
    let r = RI + (RC + RR) * x;
    let u = (U0 + (U0 * U0 - 4.0 * 0.5e6 * r).sqrt()) / 2.0;
    assert!((sol.trains[0].voltage_v - u).abs() < 1e-8);
    assert_eq!(sol.substations[1].state, SubstationState::OutOfService);
    assert_eq!(sol.substations[1].current_a, 0.0);
    // Its point still shows the line voltage there (no current beyond the vehicle).
    assert!((sol.substations[1].voltage_v - u).abs() < 1e-8);
    // Back in service: the two-end feed.
    net.set_in_service(1, true).unwrap();
    let sol = net.solve(&[TrainLoad::new(at(0, x), 0.5e6)]).unwrap();
    assert!(sol.trains[0].voltage_v > u + 1.0);
    assert_balance(sol);
    // All out: the vehicle is unsupplied.
    net.set_in_service(0, false).unwrap();
    net.set_in_service(1, false).unwrap();
    let sol = net.solve(&[TrainLoad::new(at(0, x), 0.5e6)]).unwrap();
    assert_eq!(sol.trains[0].state, TrainState::Unsupplied);
}

#[test]
fn ideal_junction_and_vehicles_at_fixed_points() {
    // T1 (2000 m) joined end to start to T2 (1500 m) by an ideal link: one 3500 m line.
    let link = Link { from: at(0, 2000.0), to: at(1, 0.0), contact_ohm: 0.0, return_ohm: 0.0 };
    let mut net =
        SupplyNetwork::new(&[tram(2000.0), tram(1500.0)], &[link], &[Substation::diode(at(0, 0.0), U0, RI)]).unwrap();
    for &(k, x, dist) in &[(1, 700.0, 2700.0), (0, 2000.0, 2000.0), (1, 0.0, 2000.0), (0, 0.0, 0.0)] {
        let p = 0.3e6;
        let sol = net.solve(&[TrainLoad::new(at(k, x), p)]).unwrap();
        let r = RI + (RC + RR) * dist;
        let u = (U0 + (U0 * U0 - 4.0 * p * r).sqrt()) / 2.0;
        assert!((sol.trains[0].voltage_v - u).abs() < 1e-8, "({k}, {x}): {} vs {u}", sol.trains[0].voltage_v);
        assert_balance(sol);
    }
    // Two vehicles at the same point share the node.
    let sol = net.solve(&[TrainLoad::new(at(1, 700.0), 0.1e6), TrainLoad::new(at(1, 700.0), 0.2e6)]).unwrap();
    let r = RI + (RC + RR) * 2700.0;
    let u = (U0 + (U0 * U0 - 4.0 * 0.3e6 * r).sqrt()) / 2.0;
    assert!((sol.trains[0].voltage_v - u).abs() < 1e-8 && (sol.trains[1].voltage_v - u).abs() < 1e-8);
}

#[test]
fn a_voltage_limited_vehicle_at_a_substation_point() {
    // Regenerating exactly at a diode substation's point (a fixed point), nothing else.
    let mut net = SupplyNetwork::new(&[tram(3000.0)], &[], &[Substation::diode(at(0, 1000.0), U0, RI)]).unwrap();
    let t = TrainLoad { max_voltage_v: 900.0, ..TrainLoad::new(at(0, 1000.0), -0.5e6) };
    let m = TrainLoad::new(at(0, 3000.0), 0.3e6);
    let sol = net.solve(&[t, m]).unwrap();
    assert_eq!(sol.trains[0].state, TrainState::VoltageLimited);
    assert!((sol.trains[0].voltage_v - 900.0).abs() < 1e-9);
    let r = (RC + RR) * 2000.0;
    let u = (900.0 + (900.0f64 * 900.0 - 4.0 * 0.3e6 * r).sqrt()) / 2.0;
    assert!((sol.trains[1].voltage_v - u).abs() < 1e-7);
    assert_eq!(sol.substations[0].state, SubstationState::Blocked);
    assert_balance(sol);
}

#[test]
fn bad_input_names_the_item() {
    let e = SupplyNetwork::new(&[tram(-1.0)], &[], &[]).unwrap_err();
    assert_eq!(e.location.key.as_deref(), Some("conductors[0].length_m"));
    let e = SupplyNetwork::new(&[tram(100.0)], &[], &[Substation::diode(at(0, 150.0), U0, RI)]).unwrap_err();
    assert_eq!(e.location.key.as_deref(), Some("substations[0].at"));
    let e = SupplyNetwork::new(&[tram(100.0)], &[], &[Substation::diode(at(0, 50.0), U0, -RI)]).unwrap_err();
    assert_eq!(e.location.key.as_deref(), Some("substations[0].internal_ohm"));
    let l = Link { from: at(0, 0.0), to: at(3, 0.0), contact_ohm: 0.0, return_ohm: 0.0 };
    let e = SupplyNetwork::new(&[tram(100.0)], &[l], &[]).unwrap_err();
    assert_eq!(e.location.key.as_deref(), Some("links[0].to"));
    let mut net = SupplyNetwork::new(&[tram(100.0)], &[], &[Substation::diode(at(0, 0.0), U0, RI)]).unwrap();
    let e = Error::from(net.solve(&[TrainLoad::new(at(0, 50.0), 1e5), TrainLoad::new(at(0, 101.0), 1e5)]).unwrap_err());
    assert_eq!(e.location.key.as_deref(), Some("trains[1].at"));
    let e = Error::from(net.solve(&[TrainLoad::new(at(0, 50.0), f64::NAN)]).unwrap_err());
    assert_eq!(e.location.key.as_deref(), Some("trains[0].power_w"));
}

#[test]
fn warm_started_time_loop_is_consistent_with_cold_solves() {
    let len = 6000.0;
    let subs = [
        Substation::diode(at(0, 0.0), U0, RI),
        Substation::reversible(at(0, 3000.0), U0, RI),
        Substation::diode(at(0, len), U0, RI),
    ];
    let mut warm = SupplyNetwork::new(&[tram(len)], &[], &subs).unwrap();
    let mut total_iter = 0;
    for step in 0..400 {
        let s = step as f64;
        let trains = [
            TrainLoad::new(at(0, (15.0 * s) % len), 0.5e6 * (1.0 + (0.05 * s).sin())),
            TrainLoad {
                max_voltage_v: 900.0,
                ..TrainLoad::new(at(0, len - (12.0 * s) % len), -0.6e6 * (1.0 + (0.03 * s).cos()))
            },
            TrainLoad::new(at(0, (2000.0 + 9.0 * s) % len), 0.3e6),
        ];
        let a = warm.solve(&trains).unwrap().clone();
        total_iter += a.iterations;
        assert_balance(&a);
        let mut cold = SupplyNetwork::new(&[tram(len)], &[], &subs).unwrap();
        let b = cold.solve(&trains).unwrap();
        for (x, y) in a.trains.iter().zip(&b.trains) {
            assert!((x.voltage_v - y.voltage_v).abs() < 1e-6, "step {step}: {} vs {}", x.voltage_v, y.voltage_v);
        }
    }
    let mean = total_iter as f64 / 400.0;
    assert!(mean < 4.0, "warm start should need few iterations, got {mean}");
}

#[test]
fn vehicles_a_tenth_of_a_millimetre_apart_or_from_a_node_still_solve() {
    // 0.1 mm of line is 1.3e-8 Ohm: its conductance (7.6e7 S) times the rounding of an 800 V
    // potential is a current mismatch of about 1e-5 A, which no iteration can reduce.
    let len = 4000.0;
    let subs = [Substation::diode(at(0, 0.0), U0, RI), Substation::diode(at(0, len), U0, RI)];
    let mut net = SupplyNetwork::new(&[tram(len)], &[], &subs).unwrap();
    let (x, d, p) = (1500.0, 1e-4, 0.3e6);
    let sol = net.solve(&[TrainLoad::new(at(0, x), p), TrainLoad::new(at(0, x + d), p)]).unwrap();
    // Independent solution: node 1 at x, node 2 at x + d. Kirchhoff at node 1 gives u2 from
    // u1; the remaining equation at node 2 is solved by bisection on u1.
    let (r1, r2, rd) = (RI + (RC + RR) * x, RI + (RC + RR) * (len - x - d), (RC + RR) * d);
    let u2_of = |u1: f64| u1 + rd * (p / u1 - (U0 - u1) / r1);
    let f = |u1: f64| {
        let u2 = u2_of(u1);
        (U0 - u2) / r2 + (u1 - u2) / rd - p / u2
    };
    let u1 = bisect(f, U0 / 2.0, U0);
    assert!((sol.trains[0].voltage_v - u1).abs() < 1e-6, "{} vs {u1}", sol.trains[0].voltage_v);
    assert!((sol.trains[1].voltage_v - u2_of(u1)).abs() < 1e-6);
    assert_balance(sol);
    // A vehicle 0.1 mm from a substation: the substation's resistance plus 0.1 mm of line.
    let mut one = SupplyNetwork::new(&[tram(len)], &[], &subs[..1]).unwrap();
    let sol = one.solve(&[TrainLoad::new(at(0, d), p)]).unwrap();
    let r = RI + (RC + RR) * d;
    let u = (U0 + (U0 * U0 - 4.0 * p * r).sqrt()) / 2.0;
    assert!((sol.trains[0].voltage_v - u).abs() < 1e-8, "{} vs {u}", sol.trains[0].voltage_v);
    assert_balance(sol);
}
