//! Benchmark of the coupled simulation: load a scenario, run it once recording every step
//! and once with the summary only (`record_every = 0`), and print wall time, vehicle-steps,
//! time per vehicle-step, peak memory and the energy audit's balance error.
//!
//! `cargo run --release -p railwatt-core --example bench_sim -- SCENARIO.toml [--summary-only] [--recorded-only] [--voltages FILE.f64] [--earth FILE.f64]`
//!
//! `--voltages` writes the recorded run's voltage columns for a comparison of two builds;
//! `--earth` its rail potentials and stray current figures (`write_earth`).
//!
//! The scenario of the project's benchmark comes from `benches/gen_double_track.py`.

use std::time::Instant;

use railwatt_core::build::Simulation;
use railwatt_core::record::columns::ColumnRef;
use railwatt_core::record::Output;

#[path = "../tests/common/mod.rs"]
mod common;
use common::{peak_rss_kb, status_kb, Digest};

/// Resident memory now in kB (Linux `VmRSS`), if known.
fn rss_kb() -> Option<u64> {
    status_kb("VmRSS:")
}

/// CPU time of this process, user plus system (s), from `/proc/self/stat` (10 ms ticks):
/// on a shared machine it shows the work done, where the wall time also counts waiting.
fn cpu_s() -> f64 {
    let Ok(stat) = std::fs::read_to_string("/proc/self/stat") else { return f64::NAN };
    // Fields after the parenthesised command name; utime and stime are fields 14 and 15.
    let rest = stat.rsplit_once(')').map_or("", |r| r.1);
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks = |i: usize| f.get(i).and_then(|x| x.parse::<f64>().ok()).unwrap_or(f64::NAN);
    (ticks(11) + ticks(12)) / 100.0
}

/// Resets the peak to the current resident size (Linux >= 4.0); false if not possible.
fn reset_peak_rss() -> bool {
    std::fs::write("/proc/self/clear_refs", "5").is_ok()
}

/// Bytes the recorded columns hold (allocated capacity).
fn column_bytes(out: &Output) -> (usize, usize) {
    (out.vehicles.allocated_bytes(), out.substations.allocated_bytes())
}

/// A digest of every recorded value and of the summary (FNV-1a over the bits), to check that
/// an optimisation leaves the results bit for bit unchanged.
fn digest(out: &Output) -> u64 {
    let mut h = Digest::new();
    h.columns(&out.vehicles.columns());
    h.columns(&out.substations.columns());
    canonical_json(&out.summary.to_value()).bytes().for_each(|b| h.eat(b as u64));
    h.0
}

/// JSON text with the keys of every object in sorted order, whatever order the summary
/// keeps them in, so that the digest depends on the values only.
fn canonical_json(value: &serde_json::Value) -> String {
    use serde_json::Value;
    match value {
        Value::Object(map) => {
            let mut keys: Vec<&String> = map.keys().collect();
            keys.sort();
            let fields: Vec<String> =
                keys.iter().map(|k| format!("{}:{}", Value::String((*k).clone()), canonical_json(&map[*k]))).collect();
            format!("{{{}}}", fields.join(","))
        }
        Value::Array(items) => format!("[{}]", items.iter().map(canonical_json).collect::<Vec<_>>().join(",")),
        other => other.to_string(),
    }
}

/// The file after `flag` (`--voltages`, `--earth`): where the recorded run writes.
fn path_after(flag: &str) -> Option<String> {
    let args: Vec<String> = std::env::args().collect();
    args.iter().position(|a| a == flag).and_then(|i| args.get(i + 1).cloned())
}

/// Little-endian f64 values into `path`, or the process ends with the error.
fn write_f64(path: &str, values: &[f64]) {
    let bytes: Vec<u8> = values.iter().flat_map(|x| x.to_le_bytes()).collect();
    if let Err(e) = std::fs::write(path, bytes) {
        eprintln!("error: {path}: {e}");
        std::process::exit(1);
    }
}

/// Every recorded voltage column (vehicles, then substations) as little-endian f64 into
/// `path`: two builds' files compare value by value (e.g. with numpy) where the arithmetic
/// changed and the digests differ.
fn write_voltages(out: &Output, path: &str) {
    if out.vehicles.is_empty() {
        return;
    }
    write_f64(path, &columns_ending(out, "voltage_v"));
}

/// The recorded f64 columns whose names end with `suffix`, vehicles then substations.
fn columns_ending(out: &Output, suffix: &str) -> Vec<f64> {
    let mut values = Vec::new();
    for columns in [out.vehicles.columns(), out.substations.columns()] {
        for (name, c) in columns.iter() {
            if let (true, ColumnRef::F64(v)) = (name.ends_with(suffix), c) {
                values.extend_from_slice(v);
            }
        }
    }
    values
}

/// The return circuit's results as little-endian f64 into `path`, in this order: the
/// recorded `rail_potential_v` columns, the table of extremes (`min_v`, then `max_v`), the
/// summary's extremes, exceedance count and exceedances (peak, start, duration), the stray
/// current (mean, max, charge, then each track's mean) and the earth losses (kWh): two
/// builds' files compare value by value.
fn write_earth(out: &Output, path: &str) {
    let mut values = columns_ending(out, "rail_potential_v");
    values.extend_from_slice(&out.rail_potential.min_v);
    values.extend_from_slice(&out.rail_potential.max_v);
    if let Some(r) = &out.summary.rail_potential {
        values.extend([r.min_v, r.max_v, r.exceedance_count as f64]);
        r.exceedances.iter().for_each(|e| values.extend([e.peak_v, e.start_s, e.duration_s]));
    }
    if let Some(s) = &out.summary.stray_current {
        values.extend([s.mean_a, s.max_a, s.charge_ah]);
        values.extend(s.tracks.values().map(|t| t.mean_a));
    }
    values.push(out.summary.energy_kwh.earth_losses);
    write_f64(path, &values);
}

/// Vehicle-steps of a run: the time every vehicle spent on the network over the step.
fn vehicle_steps(out: &Output, dt_s: f64) -> f64 {
    out.summary.vehicles.values().map(|v| (v.active_s / dt_s).round()).sum()
}

/// Runs one copy of the simulation and prints its figures.
fn bench(label: &str, base: &Simulation, record_every: u32) {
    let mut sim = base.clone();
    sim.record_every = record_every;
    let reset = reset_peak_rss();
    let rss_before_kb = rss_kb().unwrap_or(0);
    let cpu0 = cpu_s();
    let start = Instant::now();
    let out = match sim.run(&mut |_| true) {
        Ok(out) => out,
        Err(e) => {
            eprintln!("error: {e}");
            std::process::exit(1);
        }
    };
    let wall_s = start.elapsed().as_secs_f64();
    let cpu_run_s = cpu_s() - cpu0;
    let peak_kb = peak_rss_kb().unwrap_or(0);
    let steps = out.summary.steps;
    let vsteps = vehicle_steps(&out, sim.dt_s);
    let (vbytes, sbytes) = column_bytes(&out);
    let solver = &out.summary.solver;
    println!("[{label}] record_every {record_every}");
    println!("  wall_s {wall_s:.3} cpu_s {cpu_run_s:.2}");
    println!("  steps {steps} ({:.2} h simulated)", steps as f64 * sim.dt_s / 3600.0);
    println!("  vehicle_steps {vsteps:.0} (mean {:.1} vehicles in service)", vsteps / steps.max(1) as f64);
    println!(
        "  ns_per_vehicle_step {:.1} (cpu {:.1})",
        wall_s * 1e9 / vsteps.max(1.0),
        cpu_run_s * 1e9 / vsteps.max(1.0)
    );
    println!(
        "  peak_rss_mb {:.1}{} (before the run {:.1})",
        peak_kb as f64 / 1024.0,
        if reset { "" } else { " (process peak, not reset)" },
        rss_before_kb as f64 / 1024.0
    );
    println!(
        "  recorded_rows vehicles {} ({:.1} MB), substations {} ({:.1} MB)",
        out.vehicles.len(),
        vbytes as f64 / 1e6,
        out.substations.len(),
        sbytes as f64 / 1e6
    );
    println!(
        "  solver solves {} iterations_mean {:.2} max_iterations {} continuations {}",
        solver.solves.unwrap_or(0),
        solver.iterations_mean.unwrap_or(0.0),
        solver.max_iterations.unwrap_or(0),
        solver.continuations.unwrap_or(0)
    );
    println!(
        "  balance_error_rel {:.3e} worst_step_residual_w {:.3e}",
        out.summary.balance_error_rel,
        solver.worst_step_residual_w.unwrap_or(f64::NAN)
    );
    println!("  digest {:016x}", digest(&out));
    if let Some(path) = path_after("--voltages") {
        write_voltages(&out, &path);
    }
    if let (Some(path), false) = (path_after("--earth"), out.vehicles.is_empty()) {
        write_earth(&out, &path);
    }
    let e = &out.summary.energy_kwh;
    println!(
        "  energy_kwh substations_out {:.1} pantograph_in {:.1} regen_to_line {:.1} losses {:.1}",
        e.substations_out,
        e.pantograph_in,
        e.regen_to_line,
        e.conductor_losses + e.substation_losses
    );
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(path) = args.iter().find(|a| !a.starts_with("--") && !a.ends_with(".f64")) else {
        eprintln!("usage: bench_sim SCENARIO.toml [--summary-only] [--recorded-only] [--voltages FILE.f64] [--earth FILE.f64]");
        std::process::exit(2);
    };
    let start = Instant::now();
    let sim = match Simulation::load(path) {
        Ok(sim) => sim,
        Err(e) => {
            eprintln!("error: {e}");
            std::process::exit(1);
        }
    };
    let load_s = start.elapsed().as_secs_f64();
    let (nodes, _) = sim.electrical.as_ref().map_or((0, 0), |e| e.network.fixed_system_size());
    println!(
        "{path}: {} runs, {} substations, {} supply unknowns; load_s {load_s:.3}, rss_mb {:.1}",
        sim.runs.len(),
        sim.electrical.as_ref().map_or(0, |e| e.substation_ids.len()),
        nodes,
        rss_kb().unwrap_or(0) as f64 / 1024.0
    );
    if !args.iter().any(|a| a == "--summary-only") {
        bench("recorded", &sim, 1);
    }
    if !args.iter().any(|a| a == "--recorded-only") {
        bench("summary", &sim, 0);
    }
}
