//! Fixtures shared by the integration tests and the benchmark examples, so that every one of
//! them means the same tram and the same line. Tests take them with `mod common;`, examples
//! with `#[path = "../tests/common/mod.rs"] mod common;`.

// Each test crate and example uses only some of these.
#![allow(dead_code)]

use railwatt_core::vehicle::{Efficiency, ElectricBrake, Traction, Vehicle};

// Tram supply values (docs/parameters.md, "Supply"): 790 V, 33 mΩ, 0.131 + 0.018 Ω/km.
/// Substation no-load voltage (V).
pub const U0: f64 = 790.0;
/// Substation internal resistance (Ω).
pub const RI: f64 = 0.033;
/// Contact line resistance (Ω/m).
pub const RC: f64 = 0.131e-3;
/// Return (two rails) resistance (Ω/m).
pub const RR: f64 = 0.018e-3;

/// The 70 t reference tram (docs/parameters.md, "Test and benchmark tram"): Davis
/// (780 + 0.0064 M) + 0.000504 M v + 4.71 v^2, 600 kW, 100 kN starting effort,
/// eta 0.85 / 0.8, 35 kW auxiliaries.
pub fn tram() -> Vehicle {
    let m = 70_000.0;
    Vehicle {
        mass_kg: m,
        rotating_mass_factor: 1.06,
        length_m: 32.0,
        max_speed_mps: 70.0 / 3.6,
        davis_a_n: 780.0 + 0.0064 * m,
        davis_b_n_per_mps: 0.000504 * m,
        davis_c_n_per_mps2: 4.71,
        tunnel_factor: 1.5,
        traction: Traction::ForcePower { start_force_n: 100_000.0, power_w: 600_000.0 },
        electric_brake: ElectricBrake { max_force_n: 90_000.0, max_power_w: 700_000.0, fade_below_mps: 2.0 / 3.6 },
        service_decel_mps2: 1.0,
        max_decel_mps2: 2.5,
        traction_efficiency: Efficiency::Constant(0.85),
        regen_efficiency: Efficiency::Constant(0.8),
        aux_power_w: 35_000.0,
        category: None,
    }
}

/// railML 2.2 of one straight 750 V track `t1` of `length_m`, with OCP `A` at its
/// begin, `B` at its end and `mid` (id, name) half-way.
pub fn straight_line_railml(length_m: f64, mid: (&str, &str)) -> String {
    let (mid_id, mid_name) = mid;
    let half_m = length_m / 2.0;
    format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<railml xmlns="http://www.railml.org/schemas/2013" version="2.2">
  <infrastructure id="inf" name="line">
    <tracks>
      <track id="t1" name="Track 1">
        <trackTopology>
          <trackBegin id="b" pos="0"><openEnd id="oe1"/></trackBegin>
          <trackEnd id="e" pos="{length_m}"><openEnd id="oe2"/></trackEnd>
          <crossSections>
            <crossSection id="cs0" ocpRef="A" pos="0"/>
            <crossSection id="cs1" ocpRef="{mid_id}" pos="{half_m}"/>
            <crossSection id="cs2" ocpRef="B" pos="{length_m}"/>
          </crossSections>
        </trackTopology>
        <trackElements>
          <electrificationChanges>
            <electrificationChange id="ec" pos="0" type="overhead" voltage="750" frequency="0"/>
          </electrificationChanges>
        </trackElements>
      </track>
    </tracks>
    <operationControlPoints>
      <ocp id="A" name="A"/>
      <ocp id="{mid_id}" name="{mid_name}"/>
      <ocp id="B" name="B"/>
    </operationControlPoints>
  </infrastructure>
</railml>"#
    )
}

/// A value from `/proc/self/status` in kB (`VmHWM:` peak, `VmRSS:` now), if known (Linux).
pub fn status_kb(key: &str) -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with(key))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

/// Peak resident memory of this process in kB (Linux `VmHWM`), if known.
pub fn peak_rss_kb() -> Option<u64> {
    status_kb("VmHWM:")
}

/// FNV-1a over 64-bit words: the benchmarks' digests of results, to check that an
/// optimisation leaves them bit for bit unchanged.
pub struct Digest(pub u64);

impl Digest {
    pub fn new() -> Digest {
        Digest(0xcbf2_9ce4_8422_2325)
    }

    pub fn eat(&mut self, x: u64) {
        for b in x.to_le_bytes() {
            self.0 = (self.0 ^ b as u64).wrapping_mul(0x0100_0000_01b3);
        }
    }

    /// A table's kernel columns: the integer columns first, then the float columns, each in
    /// table order, every value's bits.
    pub fn columns(&mut self, columns: &[(&str, railwatt_core::record::columns::ColumnRef<'_>)]) {
        use railwatt_core::record::columns::ColumnRef;
        for (_, c) in columns {
            if let ColumnRef::U32(v) = c {
                v.iter().for_each(|&x| self.eat(x as u64));
            }
        }
        for (_, c) in columns {
            if let ColumnRef::F64(v) = c {
                v.iter().for_each(|&x| self.eat(x.to_bits()));
            }
        }
    }
}
