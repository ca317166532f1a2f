//! The fixed structure of the supply network: built once (`build.rs` makes it), then only
//! read. The solver keeps everything that changes from step to step.
//!
//! Vocabulary:
//! - a *fixed point* is a place on a conductor where the structure is: a conductor end, a
//!   link end, a substation. Fixed points joined by ideal (zero-resistance) links are one
//!   *node*;
//! - a *span* is the stretch of a conductor between two consecutive fixed points; the
//!   vehicles of a step sit in spans (or on fixed points);
//! - an *unknown* is a contact or return potential of the condensed system the solver
//!   factors. The reference return of each fed part of the network, and everything in an
//!   unfed part, is no unknown ([`NONE`]).

use std::ops::Range;

use super::ldl::{LdlPattern, Slot};
use super::{Conductor, Earth, Link, Substation};

/// Marks an unknown that is not in the system (a reference potential or an unfed island).
pub(crate) const NONE: u32 = u32::MAX;

/// The supply network's fixed structure: what the solver reads each step.
#[derive(Debug, Clone)]
pub struct Network {
    pub(super) conductors: Vec<Conductor>,
    pub(super) links: Vec<Link>,
    pub(super) substations: Vec<Substation>,
    /// Fixed points of conductor k: `conductor_points[k]..conductor_points[k + 1]`, sorted by offset.
    pub(super) conductor_points: Vec<u32>,
    /// Spans of conductor k: `conductor_spans[k]..conductor_spans[k + 1]`, in order.
    pub(super) conductor_spans: Vec<u32>,
    pub(super) points: Vec<FixedPoint>,
    pub(super) spans: Vec<Span>,
    /// Resistive (non-ideal) link branches.
    pub(super) branches: Vec<Branch>,
    /// Per substation: where it feeds and whether it takes part.
    pub(super) feeds: Vec<Feed>,
    /// The return circuit's connection to earth, as given.
    pub(super) earth: Earth,
    /// Per conductor: its return's conductance to earth (S/m), 0 where none.
    pub(super) return_earth_s_per_m: Vec<f64>,
    /// Earthing of substations and voltage limiters: devices from a return to earth.
    pub(super) devices: Vec<EarthDevice>,
    /// Anything connects a return to earth (leakage or a device): the solver's earth terms
    /// run only then.
    pub(super) earthed: bool,
    /// Per conductor: whether its contact and return reach an in-service substation.
    pub(super) supplied: Vec<bool>,
    /// Per conductor: loads closer than this (m) to each other or to a fixed point share a
    /// node: the stretch between them is an ideal joint on both sides.
    pub(super) merge_m: Vec<f64>,
    /// Symbolic factorisation of the condensed system.
    pub(super) pattern: LdlPattern,
    /// No-load potential of each unknown (V): the first guess of a cold solve.
    pub(super) no_load_potential_v: Vec<f64>,
    /// Largest in-service no-load (or inverter) voltage (V), at least 1: the scale for
    /// voltage tolerances and divergence checks.
    pub(super) voltage_scale_v: f64,
    /// Largest conductance of the fixed system (S): spans, links, substations.
    pub(super) max_conductance_s: f64,
    /// Per unknown: the conductances that meet at it (S), for the rounding of its mismatch,
    /// and their sum.
    pub(super) incident_s: Vec<f64>,
    pub(super) incident_sum_s: f64,
}

/// A fixed point and its place in the condensed system.
#[derive(Debug, Clone, Copy)]
pub(crate) struct FixedPoint {
    /// Metres from its conductor's start.
    pub(crate) offset_m: f64,
    /// Unknowns of its contact and its return potential (`NONE` when not in the system).
    pub(crate) contact: u32,
    pub(crate) ret: u32,
    /// The first fixed point with the same two unknowns: vehicles there share one node.
    pub(crate) node: u32,
    /// Slots of the contact and return diagonals and of the (contact, return) pair.
    pub(crate) diag_c: Slot,
    pub(crate) diag_r: Slot,
    pub(crate) pair: Slot,
}

/// Which sides of a conductor are ideal (no resistance to speak of, [`IDEAL_OHM`](super::IDEAL_OHM)):
/// all the points of an ideal side are one node, and a vehicle on it is joined to that node.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub(crate) enum Ideal {
    #[default]
    Neither,
    Contact,
    Return,
    Both,
}

impl Ideal {
    /// Whether the contact side is ideal.
    #[inline]
    pub(crate) fn contact(self) -> bool {
        matches!(self, Ideal::Contact | Ideal::Both)
    }

    /// Whether the return side is ideal.
    #[inline]
    pub(crate) fn ret(self) -> bool {
        matches!(self, Ideal::Return | Ideal::Both)
    }
}

/// The stretch of a conductor between fixed points `a` and `a + 1`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Span {
    pub(crate) conductor: u32,
    pub(crate) a: u32,
    /// Conductances of the whole span's contact and return (S); 0 on an ideal side (its two
    /// ends are one unknown).
    pub(crate) contact_s: f64,
    pub(crate) return_s: f64,
    /// The leakage of its return to earth as the shunt of its π at each end (S), 0 without
    /// leakage; `return_s` is then the π's series conductance.
    pub(crate) return_shunt_s: f64,
    /// Its conductor's ideal sides.
    pub(crate) ideal: Ideal,
    /// Unknowns (cA, rA, cB, rB) of its end points.
    pub(crate) vars: [u32; 4],
    /// Slots of the 4×4 block on `vars`: 4 diagonals, then pairs (0,1) (0,2) (0,3) (1,2)
    /// (1,3) (2,3).
    pub(crate) slots: [Slot; 10],
}

/// A resistive link branch between two unknowns.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Branch {
    pub(crate) a: u32,
    pub(crate) b: u32,
    /// Its conductance (S).
    pub(crate) conductance_s: f64,
    /// Slots of (a, b), (a, a) and (b, b).
    pub(crate) pair: Slot,
    pub(crate) da: Slot,
    pub(crate) db: Slot,
}

/// How a device between a return and earth conducts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum DeviceLaw {
    /// A resistance (Ω): a substation's earthing.
    Resistor { ohm: f64 },
    /// Conducts while the return is below −threshold (V), through its resistance (Ω).
    Diode { threshold_v: f64, ohm: f64 },
    /// Conducts while |return| is above the threshold (V), through its resistance (Ω).
    Limiter { threshold_v: f64, ohm: f64 },
}

impl DeviceLaw {
    /// Its resistance when conducting (Ω).
    #[inline]
    pub(crate) fn ohm(self) -> f64 {
        match self {
            DeviceLaw::Resistor { ohm } | DeviceLaw::Diode { ohm, .. } | DeviceLaw::Limiter { ohm, .. } => ohm,
        }
    }
}

/// What a device belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum DeviceOwner {
    Substation(u32),
    Limiter(u32),
}

/// A device from a return to earth at a fixed point.
#[derive(Debug, Clone, Copy)]
pub(crate) struct EarthDevice {
    pub(crate) law: DeviceLaw,
    pub(crate) owner: DeviceOwner,
    /// Its fixed point.
    pub(crate) point: u32,
    /// In the system: its owner in service and its return an unknown.
    pub(crate) active: bool,
}

/// Where a substation feeds.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Feed {
    /// Its fixed point.
    pub(crate) point: u32,
    /// In service and on a fed part of the network.
    pub(crate) active: bool,
}

impl Network {
    /// Number of conductors.
    pub fn conductor_count(&self) -> usize {
        self.conductors.len()
    }

    /// Number of substations.
    pub fn substation_count(&self) -> usize {
        self.substations.len()
    }

    /// Conductor `k`'s return conductance to earth (S/m).
    pub fn return_earth_s_per_m(&self, k: usize) -> f64 {
        self.return_earth_s_per_m.get(k).copied().unwrap_or(0.0)
    }

    /// Whether substation `s` has an earthing (earthed or by a diode).
    pub fn is_earthed_substation(&self, s: usize) -> bool {
        self.devices.iter().any(|d| d.owner == DeviceOwner::Substation(s as u32))
    }

    /// Unknowns in the condensed fixed system and strictly lower entries of its factor.
    pub fn fixed_system_size(&self) -> (usize, usize) {
        (self.pattern.unknowns(), self.pattern.nnz())
    }

    /// Whether a vehicle on this conductor can be fed (its contact and its return reach an
    /// in-service substation).
    pub fn is_supplied(&self, conductor: usize) -> bool {
        self.supplied.get(conductor).copied().unwrap_or(false)
    }

    /// Index range of conductor `k`'s fixed points in `points`.
    #[inline]
    pub(super) fn points_of(&self, k: usize) -> Range<usize> {
        self.conductor_points[k] as usize..self.conductor_points[k + 1] as usize
    }

    /// Voltage (contact minus return) at fixed point `fp` for the unknowns' values `v`.
    #[inline]
    pub(super) fn point_voltage(&self, v: &[f64], fp: usize) -> f64 {
        let p = &self.points[fp];
        pot(v, p.contact) - pot(v, p.ret)
    }
}

/// The value of unknown `i` in `v`; 0 for the reference and unfed parts. `NONE` lies
/// beyond every vector's end, so the one bounds check also tells it (no second branch).
#[inline]
pub(crate) fn pot(v: &[f64], i: u32) -> f64 {
    debug_assert!(i == NONE || (i as usize) < v.len(), "unknown {i} of {}", v.len());
    v.get(i as usize).copied().unwrap_or(0.0)
}

/// Adds `x` to unknown `i`'s entry of `v` (nothing for `NONE`, as in [`pot`]).
#[inline]
pub(crate) fn add_at(v: &mut [f64], i: u32, x: f64) {
    debug_assert!(i == NONE || (i as usize) < v.len(), "unknown {i} of {}", v.len());
    if let Some(e) = v.get_mut(i as usize) {
        *e += x;
    }
}
