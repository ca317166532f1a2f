//! What the ngspice comparisons share: a small deterministic generator for random cases,
//! railwatt's solution of a case with its demands halved until it is solvable, and
//! ngspice run in batch mode on a netlist, its printed values read back.

// Each test crate uses only some of these.
#![allow(dead_code)]

use std::collections::HashMap;
use std::process::Command;

use railwatt_core::error::ErrorKind;
use railwatt_core::supply::{Conductor, Solution, SupplyNetwork, TrainLoad};

/// The case's solution, its demands halved until the state is solvable (heavy random
/// demands may exceed the line); any failure but "no solution" fails the test.
pub fn solve_halving(net: &mut SupplyNetwork, trains: &mut [TrainLoad], case_no: usize) -> Option<Solution> {
    for _ in 0..8 {
        match net.solve(trains) {
            Ok(s) => return Some(s.clone()),
            Err(e) => {
                assert_eq!(e.kind(), ErrorKind::NoSolution, "case {case_no}: {e}");
                trains.iter_mut().for_each(|t| t.power_w *= 0.5);
            }
        }
    }
    None
}

/// splitmix64: a small deterministic generator, enough for test cases.
pub struct Rng(pub u64);

impl Rng {
    pub fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    pub fn f(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
    pub fn range(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.f()
    }
    pub fn int(&mut self, a: usize, b: usize) -> usize {
        a + (self.next() % (b - a + 1) as u64) as usize
    }
    pub fn chance(&mut self, p: f64) -> bool {
        self.f() < p
    }
}

/// `n` conductors drawn at random: length (m, whole metres) and the contact and return
/// resistances (Ω/km), each within its range, drawn in that order.
pub fn random_conductors(
    rng: &mut Rng,
    n: usize,
    length_m: (f64, f64),
    contact_ohm_per_km: (f64, f64),
    return_ohm_per_km: (f64, f64),
) -> Vec<Conductor> {
    (0..n)
        .map(|_| Conductor {
            length_m: rng.range(length_m.0, length_m.1).round(),
            contact_ohm_per_m: rng.range(contact_ohm_per_km.0, contact_ohm_per_km.1) * 1e-3,
            return_ohm_per_m: rng.range(return_ohm_per_km.0, return_ohm_per_km.1) * 1e-3,
        })
        .collect()
}

/// ngspice's printed values; `"stepped"` is 1 when its Newton iteration from the nodeset
/// (railwatt's state) did not converge and it fell back to gmin or source stepping, which
/// may end on another equilibrium.
pub fn run_ngspice(text: &str, tag: &str) -> HashMap<String, f64> {
    let dir = std::env::temp_dir().join(format!("railwatt-ngspice-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(format!("{tag}.cir"));
    std::fs::write(&path, text).unwrap();
    let out = Command::new("ngspice").arg("-b").arg(&path).output().expect("ngspice runs");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let mut vals = HashMap::new();
    for line in stdout.lines() {
        if let Some((name, val)) = line.split_once(" = ") {
            if let Ok(v) = val.trim().parse::<f64>() {
                vals.insert(name.trim().to_string(), v);
            }
        }
    }
    let stderr = String::from_utf8_lossy(&out.stderr);
    let stepped = [&stdout, &stderr].iter().any(|o| o.contains("gmin stepping") || o.contains("source stepping"));
    vals.insert("stepped".into(), if stepped { 1.0 } else { 0.0 });
    if vals.len() == 1 {
        panic!(
            "ngspice gave no values for case {tag}:\n{stdout}\n{}\nnetlist in {}",
            String::from_utf8_lossy(&out.stderr),
            path.display()
        );
    }
    vals
}

pub fn ngspice_available() -> bool {
    Command::new("ngspice").arg("--version").output().map(|o| o.status.success()).unwrap_or(false)
}

/// Whether ngspice is here; without it a test fails unless `RAILWATT_SKIP_NGSPICE=1`
/// says to skip it.
pub fn ngspice_required() -> bool {
    if ngspice_available() {
        return true;
    }
    if std::env::var("RAILWATT_SKIP_NGSPICE").as_deref() == Ok("1") {
        eprintln!("ngspice not found: skipped (RAILWATT_SKIP_NGSPICE=1)");
        return false;
    }
    panic!("ngspice is not installed: install it (apt-get install ngspice) or set RAILWATT_SKIP_NGSPICE=1");
}
