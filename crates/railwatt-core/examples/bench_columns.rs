//! Micro benchmark of the recorder's tables: the rows of the day benchmark's vehicles table
//! (1,954,616 rows of its 20 columns) written into fresh columns, two ways in turn:
//! - each row's values one column after another (a one-row block: the way the recorder wrote
//!   its rows before `Staged`);
//! - through `Staged`, which writes a block of rows a column at a time.
//!
//! Each way runs in a process of its own, as a run's recorder does: its columns are fresh
//! memory, page-aligned, where a second table in the same process would reuse the memory
//! the first one freed. Both give the same columns (the digest, FNV-1a over every value's
//! bits, says so); the figure is the wall time per row, best of three processes each. Why
//! they differ: `Staged`'s docs.
//!
//! `cargo run --release -p railwatt-core --example bench_columns`

use std::time::Instant;

use railwatt_core::record::columns::{Rows, Staged, VehicleColumns, VehicleRow};

#[path = "../tests/common/mod.rs"]
mod common;
use common::Digest;

/// The day benchmark's vehicle-steps.
const ROWS: usize = 1_954_616;

/// Row `k`: every value its own, so that a row written to the wrong place changes the digest.
fn row(k: usize) -> VehicleRow {
    let x = k as f64;
    VehicleRow {
        time_s: x,
        vehicle_index: (k % 1052) as u32,
        track_index: (k % 2) as u32,
        leg: (k % 3) as u32,
        s_m: x + 0.5,
        path_m: x + 1.5,
        speed_mps: x + 2.5,
        accel_mps2: x + 3.5,
        tractive_force_n: x + 4.5,
        electric_brake_force_n: x + 5.5,
        friction_brake_force_n: x + 6.5,
        mech_power_w: x + 7.5,
        elec_power_w: x + 8.5,
        line_power_w: x + 9.5,
        pantograph_voltage_v: x + 10.5,
        line_current_a: x + 11.5,
        rail_potential_v: x + 12.5,
        resistor_power_w: x + 13.5,
        storage_power_w: x + 14.5,
        soc: x + 15.5,
    }
}

fn digest(table: &VehicleColumns) -> u64 {
    let mut h = Digest::new();
    h.columns(&table.columns());
    h.0
}

/// Every row written one at a time, each row's values one column after another.
fn one_row_at_a_time() -> (f64, VehicleColumns) {
    let mut table = VehicleColumns::default();
    table.reserve(ROWS);
    let started = Instant::now();
    for k in 0..ROWS {
        table.extend_rows(&[row(k)]);
    }
    (started.elapsed().as_secs_f64(), table)
}

/// Every row through `Staged`.
fn staged() -> (f64, VehicleColumns) {
    let mut rows: Staged<VehicleColumns> = Staged::default();
    rows.reserve(ROWS);
    let started = Instant::now();
    for k in 0..ROWS {
        rows.push(row(k));
    }
    let table = rows.finish();
    (started.elapsed().as_secs_f64(), table)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if let [_, flag, way] = args.as_slice() {
        assert_eq!(flag, "--way");
        let (seconds, table) = if way == "staged" { staged() } else { one_row_at_a_time() };
        assert_eq!(table.len(), ROWS);
        println!("{} {:016x}", seconds * 1e9 / ROWS as f64, digest(&table));
        return;
    }
    let ways = ["one-row", "staged"];
    let mut best = [f64::INFINITY; 2];
    let mut digests = [String::new(), String::new()];
    let me = std::env::current_exe().expect("the benchmark's own path");
    for _ in 0..3 {
        for (w, way) in ways.iter().enumerate() {
            let out = std::process::Command::new(&me).args(["--way", way]).output().expect("the benchmark runs");
            let text = String::from_utf8_lossy(&out.stdout).to_string();
            let (ns, dig) = text.trim().split_once(' ').expect("ns per row and digest");
            best[w] = best[w].min(ns.parse::<f64>().expect("ns per row"));
            digests[w] = dig.to_string();
        }
    }
    let width = VehicleColumns::default().columns().len();
    println!("{ROWS} rows of the vehicles table ({width} columns), fresh columns in a process each:");
    println!(
        "  each row's values one column after another {:6.1} ns per row (best of 3), digest {}",
        best[0], digests[0]
    );
    println!(
        "  staged (a block of rows a column at a time) {:6.1} ns per row (best of 3), digest {}",
        best[1], digests[1]
    );
    assert_eq!(digests[0], digests[1], "both ways must give the same columns");
}
