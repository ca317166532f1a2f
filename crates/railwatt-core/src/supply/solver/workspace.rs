//! The solver's buffers, reused from step to step: no allocation once they have grown.
//!
//! Unknowns of a step:
//! - the fixed unknowns (contact and return potentials of the fixed points' nodes), `fixed.v`;
//! - the potentials of the *chain nodes*, the nodes inside spans where loads are, `chain.zc`
//!   and `chain.zr`; a span's chain nodes are eliminated before the fixed system is factored;
//! - one current λ per *group* in a voltage constraint. A group is the loads at one node;
//!   groups `0..n_chain` are the chain nodes (span by span, in order along each span), the
//!   others sit at fixed points.

use super::super::ldl::Slot;
use super::super::leaky::{StretchLeak, Theta};
use super::super::network::{Network, NONE};
use super::super::TrainLoad;
use super::earth::earth_ends;
use super::laws::{self, Limit};

/// The loads at one node: all share its voltage.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Group {
    /// Its members: `order[first..end]`.
    pub(super) first: u32,
    pub(super) end: u32,
    /// Its fixed point, for a group at one (`NONE` for a chain node).
    pub(super) fp: u32,
    /// Voltage of the upper clamp set: the lowest upper clamp of its members (V; infinity
    /// when none).
    pub(super) clamp_v: f64,
    /// Voltage of the lower (hold) set: the highest hold of its members (V; negative infinity
    /// when none).
    pub(super) hold_v: f64,
    /// Voltage of the active constraint (`Clamped` or `Hold`) (V).
    pub(super) target_v: f64,
    /// Range of the active set's current at `target_v` (A): at its lower and upper powers.
    pub(super) lam_lo: f64,
    pub(super) lam_hi: f64,
    pub(super) state: Limit,
    /// Current drawn by the active set when it holds a constraint (A, negative when
    /// injecting); its value before the line search, and the Newton step's target.
    pub(super) lambda: f64,
    pub(super) lambda_old: f64,
    pub(super) lambda_new: f64,
    /// Current drawn by the other members (A) and its derivative dI/dU (S).
    pub(super) current_a: f64,
    pub(super) conductance_s: f64,
}

impl Group {
    /// Whether load `t` (a member) is in the group's active set.
    #[inline]
    pub(super) fn in_active_set(&self, t: &TrainLoad) -> bool {
        laws::in_active_set(t, self.state, self.clamp_v, self.hold_v)
    }

    /// A member's power (W), or `None` when its current is a share of λ.
    #[inline]
    pub(super) fn member_power(&self, t: &TrainLoad) -> Option<f64> {
        laws::member_power(t, self.state, self.clamp_v, self.hold_v)
    }
}

/// The group of a load on an unsupplied conductor (no node, no current).
pub(super) const NO_GROUP: u32 = NONE;

/// What a load left for the next step: its node potentials (V) and its group's state.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct LoadMemo {
    pub(super) contact_v: f64,
    pub(super) return_v: f64,
    /// The values are from a solved step.
    pub(super) warm: bool,
    pub(super) state: Limit,
    /// Its group's clamp level then (V).
    pub(super) level_v: f64,
}

/// A span's chain nodes this step and the conductances of its last segment.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct SpanNodes {
    /// Its chain nodes: groups `first..first + count`.
    pub(super) first: u32,
    pub(super) count: u32,
    /// Contact and return conductance from its last chain node to its end B (S).
    pub(super) last_contact_s: f64,
    pub(super) last_return_s: f64,
    /// Leakage shunt of that last segment at each of its ends (S).
    pub(super) last_return_shunt_s: f64,
    /// The θ of that last segment's return.
    pub(super) last_theta: Theta,
}

/// What a span's return is without vehicles on it, from its length alone (`Workspace::new`):
/// its θ and its leakage integrals' coefficients.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct SpanReturn {
    pub(super) theta: Theta,
    pub(super) leak: StretchLeak,
}

/// Elimination data of one chain node (2×2 blocks, symmetric ones as [a, b, d]).
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Elimination {
    /// Its block after the previous nodes' elimination.
    pub(super) s: [f64; 3],
    /// Its coupling to end A's (contact, return), row-major 2×2.
    pub(super) c: [f64; 4],
    /// Its right-hand side after the previous nodes' elimination.
    pub(super) ft: [f64; 2],
    /// The inverse of `s` (or the constrained equivalent).
    pub(super) w: [f64; 3],
    /// Its increment for zero increments at the span's ends.
    pub(super) om: [f64; 2],
}

/// The potentials of the fixed unknowns and what Newton needs about them.
#[derive(Debug, Clone, Default)]
pub(super) struct Fixed {
    /// Potentials (V), before the line search, and saved by the continuation.
    pub(super) v: Vec<f64>,
    pub(super) v_old: Vec<f64>,
    pub(super) v_bak: Vec<f64>,
    /// Current mismatch (A).
    pub(super) f: Vec<f64>,
    /// Newton increment (right-hand side on assembly).
    pub(super) dx: Vec<f64>,
}

/// The chain nodes: per node, its position, potentials and segment conductances.
#[derive(Debug, Clone, Default)]
pub(super) struct Chain {
    /// Offset on its conductor (m).
    pub(super) x_m: Vec<f64>,
    /// Contact and return potentials (V): now, before the line search, saved.
    pub(super) zc: Vec<f64>,
    pub(super) zr: Vec<f64>,
    pub(super) zc_old: Vec<f64>,
    pub(super) zr_old: Vec<f64>,
    pub(super) zc_bak: Vec<f64>,
    pub(super) zr_bak: Vec<f64>,
    /// Contact and return current mismatch (A).
    pub(super) fc: Vec<f64>,
    pub(super) fr: Vec<f64>,
    /// Newton increments (V).
    pub(super) dzc: Vec<f64>,
    pub(super) dzr: Vec<f64>,
    /// Contact and return conductance of the segment from the previous node (or end A) (S).
    pub(super) gc: Vec<f64>,
    pub(super) gr: Vec<f64>,
    /// Leakage shunt to earth of that segment's return at each of its ends (S): 0 without
    /// leakage and on an ideal return (whose span's leakage sits at its one unknown).
    pub(super) hr: Vec<f64>,
    /// The θ of that segment's return (0 on an ideal return).
    pub(super) theta: Vec<Theta>,
    pub(super) elim: Vec<Elimination>,
}

impl Chain {
    /// The contact and return conductances (S) from chain node `n` of span `sp` to the
    /// next node, or to the span's end B after its last.
    #[inline]
    pub(super) fn segment_after(&self, sp: &SpanNodes, n: usize) -> (f64, f64) {
        if n + 1 < (sp.first + sp.count) as usize {
            (self.gc[n + 1], self.gr[n + 1])
        } else {
            (sp.last_contact_s, sp.last_return_s)
        }
    }
}

/// Voltage constraints at fixed points, solved through a small Schur complement.
#[derive(Debug, Clone, Default)]
pub(super) struct Border {
    /// The constrained groups.
    pub(super) groups: Vec<u32>,
    /// Z = J⁻¹ B, one column per constraint.
    pub(super) z: Vec<f64>,
    /// BᵀZ (row-major) and its right-hand side, then the constraint currents' changes.
    pub(super) schur: Vec<f64>,
    pub(super) rhs: Vec<f64>,
    /// A copy of BᵀZ for its inertia.
    pub(super) scratch: Vec<f64>,
}

/// Per substation: its current into the line (A) and its Jacobian conductance (S).
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct FeedState {
    pub(super) current_a: f64,
    pub(super) conductance_s: f64,
}

/// The solver's state.
#[derive(Debug, Clone, Default)]
pub(super) struct Workspace {
    /// The previous step's solution is the starting point.
    pub(super) warm: bool,
    /// Load scale (1: the full powers; less during the continuation).
    pub(super) mu: f64,
    pub(super) fixed: Fixed,
    /// Per load: memo of the last solved step, and its group this step (`NONE`: unsupplied).
    pub(super) loads: Vec<LoadMemo>,
    pub(super) load_group: Vec<u32>,
    /// Per load: the first point of its conductor beyond it at its last placement
    /// (`placement::point_after`'s hint).
    pub(super) load_point_after: Vec<u32>,
    /// Loads to place, as (node key, offset, load), sorted.
    pub(super) sort_buf: Vec<(u32, f64, u32)>,
    /// The loads in the order they are placed (the last step's sorted order first), and
    /// which of them are listed.
    pub(super) visit: Vec<u32>,
    pub(super) listed: Vec<bool>,
    /// Loads in group order: group g's members are `order[g.first..g.end]`.
    pub(super) order: Vec<u32>,
    pub(super) groups: Vec<Group>,
    pub(super) groups_bak: Vec<Group>,
    /// Number of chain nodes (the first groups).
    pub(super) n_chain: usize,
    /// Some chain this step is on a span with an ideal side (`one_side.rs`).
    pub(super) one_sided_chain: bool,
    pub(super) chain: Chain,
    pub(super) spans: Vec<SpanNodes>,
    /// Per span: its return without vehicles.
    pub(super) span_returns: Vec<SpanReturn>,
    /// The return unknowns at the ends of leaking spans, and per span the entries of its
    /// two ends among them (`NONE` where it does not leak).
    pub(super) earth_unknowns: Vec<u32>,
    pub(super) span_earth_ends: Vec<[u32; 2]>,
    /// Per entry of `earth_unknowns`, its diagonal's slot.
    pub(super) earth_slots: Vec<Slot>,
    /// This step's leakage shunts (S): per entry of `earth_unknowns`, their sum there; per
    /// chain node, those of its two segments, zeros without leakage
    /// (`Workspace::gather_earth_shunts`).
    pub(super) earth_shunt_s: Vec<f64>,
    pub(super) chain_shunt_s: Vec<f64>,
    pub(super) feeds: Vec<FeedState>,
    /// Per earth device (network order): its current into earth (A) and conductance (S).
    pub(super) devices: Vec<FeedState>,
    pub(super) border: Border,
    /// Largest element current of the present state (A), at least 1: the scale of the
    /// relative tolerance.
    pub(super) i_scale: f64,
    /// An upper bound of every node's `floor_s` this step (S).
    pub(super) floor_bound_s: f64,
    /// Per fixed unknown, the conductances meeting at it this step (S): its rounding floor.
    pub(super) floor_s: Vec<f64>,
    /// Largest increment of the last Newton step (V).
    pub(super) max_dv: f64,
    /// The last line search took the full step.
    pub(super) full_step: bool,
    /// The last divergence was upwards (regenerated power with nowhere to go).
    pub(super) diverged_up: bool,
    /// Largest current mismatch at convergence (A).
    pub(super) last_mismatch: f64,
    /// Conductance added to every unknown's diagonal (S): 0 in Newton's method, positive in
    /// the descent, where it keeps the matrix positive definite.
    pub(super) shift_s: f64,
    /// Negative pivots of the chain nodes' blocks in the last factorisation.
    pub(super) chain_negative: u32,
    /// The last factored Jacobian, reduced by the voltage constraints, is positive definite:
    /// the state it was assembled at is a stable operating point (a small disturbance of any
    /// potential decays).
    pub(super) stable: bool,
    /// The last factorisation was at the present active set (and shift 0), so `stable` is
    /// about the present state.
    pub(super) factored_current: bool,
    /// The last factorisation can serve a chord step (`assembly::chord_step`): no voltage
    /// constraint, no chain on a span with an ideal side, no shift.
    pub(super) chord_allowed: bool,
    /// The substations' and earth devices' conductances it was factored with (S).
    pub(super) factored_feed_s: Vec<f64>,
}

impl Workspace {
    /// Buffers sized for `net`, cold.
    pub(super) fn new(net: &Network) -> Workspace {
        let nvar = net.pattern.len();
        let (earth_unknowns, span_earth_ends) = earth_ends(net);
        Workspace {
            earth_shunt_s: vec![0.0; earth_unknowns.len()],
            earth_slots: earth_unknowns.iter().map(|&i| net.pattern.slot(i, i)).collect(),
            earth_unknowns,
            span_earth_ends,
            mu: 1.0,
            fixed: Fixed {
                v: vec![0.0; nvar],
                v_old: vec![0.0; nvar],
                v_bak: vec![0.0; nvar],
                f: vec![0.0; nvar],
                dx: vec![0.0; nvar],
            },
            spans: vec![SpanNodes::default(); net.spans.len()],
            span_returns: (0..net.spans.len()).map(|s| SpanReturn::of(net, s)).collect(),
            feeds: vec![FeedState::default(); net.substations.len()],
            devices: vec![FeedState::default(); net.devices.len()],
            ..Default::default()
        }
    }

    /// Voltage (contact minus return) of group `g`'s node (V).
    #[inline]
    pub(super) fn group_voltage(&self, net: &Network, g: usize) -> f64 {
        if g < self.n_chain {
            self.chain.zc[g] - self.chain.zr[g]
        } else {
            net.point_voltage(&self.fixed.v, self.groups[g].fp as usize)
        }
    }

    /// Forgets every load's memo: the next placement starts them from the line's state.
    pub(super) fn forget_loads(&mut self) {
        for m in &mut self.loads {
            m.warm = false;
        }
    }

    /// Saves the potentials and groups (the last state the continuation reached).
    pub(super) fn backup(&mut self) {
        self.fixed.v_bak.clone_from(&self.fixed.v);
        self.chain.zc_bak.clone_from(&self.chain.zc);
        self.chain.zr_bak.clone_from(&self.chain.zr);
        self.groups_bak.clone_from(&self.groups);
    }

    /// Goes back to the saved state.
    pub(super) fn restore(&mut self) {
        self.fixed.v.clone_from(&self.fixed.v_bak);
        self.chain.zc.clone_from(&self.chain.zc_bak);
        self.chain.zr.clone_from(&self.chain.zr_bak);
        self.groups.clone_from(&self.groups_bak);
    }
}
