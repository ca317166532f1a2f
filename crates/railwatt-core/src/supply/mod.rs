//! The DC supply network: conductors, links, substations and the nodal load-flow solver.
//!
//! Build once with [`SupplyNetwork::new`], then call [`SupplyNetwork::solve`] every time step
//! with the vehicles' positions and powers. The JSON snapshot (format in README.md) is in [`snapshot`].
//!
//! # Model
//! - A conductor (one per electrified track) has a contact line and a return (rails), each a
//!   resistance per metre. Contact and return are two separate resistive networks: links join
//!   contact to contact and return to return, each with its own resistance; substations and
//!   vehicles sit between the contact and the return of their point. The voltage at a point is
//!   contact potential minus return potential.
//! - Zero-resistance links are ideal joints: their two nodes are merged when the network is
//!   built (no huge conductances); so is anything too close to zero to tell apart
//!   ([`IDEAL_OHM`], [`IDEAL_SIDE_RATIO`]): near-ideal links, conductor sides given as 0
//!   (a loop resistance put on one side), very short spans, vehicles almost at one place.
//! - A substation is a Norton source (no-load voltage U0, internal resistance Ri) behind a
//!   diode (current only into the line) or reversible (an inverter branch with its own set
//!   point and resistance takes current back above its set point), with an optional current
//!   limit |I| <= I_max and an in-service flag.
//! - A vehicle is a constant-power element: I = P/U. A regenerating vehicle (P < 0) with a
//!   maximum voltage holds U = U_max when the line would go higher, and burns the surplus in
//!   its braking resistor (vehicles at one node with different limits hold them in turn). A
//!   motoring vehicle with traction limitation draws at most
//!   A + (P − A)·clamp((U − u_zero)/(u_full − u_zero), 0, 1), A its auxiliaries, which trip
//!   below u_zero ([`TractionLimit`]).
//! - A vehicle or wayside store with [`VoltageSupport`] holds U at a minimum voltage by
//!   drawing less (its store delivers more), within a band, and optionally at a maximum by
//!   drawing more: the same active-set clamp as the regeneration limit, mirrored.
//!
//! # Solver
//! Nodal analysis, Newton on the current balance with J = G + diag(dI/dU) and an active set
//! for the piecewise elements (diodes, inverters, current limits, voltage-limited vehicles),
//! damped by a backtracking line search that keeps voltages positive. Vehicles' nodes sit in
//! the spans between fixed points; each span's chain of vehicle nodes is eliminated with 2×2
//! blocks (block-tridiagonal, O(vehicles)), leaving a condensed system on the fixed points
//! whose sparsity never changes. That system is factored by a sparse LDLᵀ whose minimum-degree
//! ordering (interleaved: consecutive columns rarely depend on each other, `ldl.rs`) and
//! symbolic pattern are computed once in `new` (the Jacobian is symmetric:
//! constant-power loads and diodes only add 2×2 symmetric stamps). A vehicle held at its
//! maximum voltage is a constraint U = U_max: inside a span it is eliminated exactly (its two
//! potentials collapse to one unknown with an offset); at a fixed point it is a bordered
//! constraint solved through a small Schur complement.
//!
//! A network of constant-power loads can have several equilibria; the solver returns a
//! stable one, where the reduced Jacobian is positive definite (every pivot of its
//! factorisation positive): Newton from the previous step's state while that branch exists,
//! else Newton from the no-load voltages, else a descent on the network's co-content (whose
//! gradient is the current mismatch, whose minima are the stable states) finished by
//! Newton. A state with no solution (demand beyond what the line can carry) is found by
//! continuation on the load scale and reported as [`SolveError::NoSolution`] (an
//! [`ErrorKind::NoSolution`](crate::error::ErrorKind::NoSolution) error once named), never
//! as NaN. A solution is accepted only when the substations' current and power balance the
//! loads' and the losses to [`BALANCE_TOLERANCE`]; otherwise [`SolveError::Unbalanced`].
//!
//! # Code
//! - `model.rs`, `solution.rs`: the input and result types (re-exported here);
//! - `network.rs`: [`Network`], the fixed structure, immutable once built; `build.rs`
//!   validates the data and makes it in named steps (fixed points, ideal joints, islands,
//!   feeding, unknowns, symbolic factorisation);
//! - `ldl.rs`: the sparse LDLᵀ, its symbolic pattern (in the network) and numeric factor
//!   (in the solver);
//! - `solver/`: the per-step state (workspace, numeric factor, solution, counters) and the
//!   load flow. It reads the network; the network never refers to it;
//! - [`failure`]: why a solve failed, as data ([`SolveError`]), and the one place that
//!   turns it into words, naming elements through the caller's [`Naming`];
//! - [`SupplyNetwork`] (here): a network with its solver, what the time loop holds.

// `!(x > 0.0)` is deliberate throughout: it also rejects NaN.
#[allow(clippy::neg_cmp_op_on_partial_ord)]
mod build;
pub mod failure;
#[allow(clippy::neg_cmp_op_on_partial_ord, clippy::needless_range_loop)]
mod ldl;
mod leaky;
mod model;
mod network;
pub mod snapshot;
mod solution;
#[allow(clippy::neg_cmp_op_on_partial_ord, clippy::needless_range_loop)]
mod solver;

pub use build::{
    EARTHING_RANGE_OHM, EARTHING_THRESHOLD_RANGE_V, EARTH_CONDUCTANCE_RANGE_S_PER_M, MAX_SOURCE_VOLTAGE_V,
    RESISTANCE_RANGE_OHM, RESISTANCE_RANGE_OHM_PER_M, SOURCE_VOLTAGE_RANGE_V,
};
pub use failure::{ByIndex, Element, LoadFault, Naming, NoSolution, SolveError, Unbalanced};
pub use leaky::{Chords, RailStretch};
pub use model::{
    Conductor, Earth, Earthing, Inverter, Link, Position, Substation, TractionLimit, TrainLoad, VoltageLimiter,
    VoltageSupport,
};
pub use network::Network;
pub use snapshot::snapshot_from_json;
pub use solution::{LimiterResult, Solution, SolverStats, SubstationResult, SubstationState, TrainResult, TrainState};
pub use solver::BALANCE_TOLERANCE;

use crate::error::Result;
use solver::Solver;

/// Positions closer than this (m) are the same point: a vehicle that close to a substation,
/// a link end or another vehicle shares its node.
pub const POSITION_TOLERANCE_M: f64 = 1e-6;

/// Resistances up to this (Ohm) are ideal joints: a link, a conductor side over its whole
/// length, a span between two fixed points on one side, the stretch of line between two
/// vehicles (or a vehicle and a fixed point) on both sides. Their ends are one node, merged
/// before solving. Potentials are numbers of about 1e-13 V resolution: across a much
/// smaller resistance the current computed from them is no better than that resolution
/// over the resistance (1e-15 Ohm: 100 A), and the factorisation loses the rest of the
/// network's conductances beside its own. Merging neglects at most this resistance's drop
/// (1 µV at 1000 A).
pub const IDEAL_OHM: f64 = 1e-9;

/// A conductor side whose resistance per metre is at most this fraction of the other
/// side's is ideal too (its share of the loop resistance is neglected).
pub const IDEAL_SIDE_RATIO: f64 = 1e-4;

/// The DC supply network with its solver: built once, solved every time step.
#[derive(Debug, Clone)]
pub struct SupplyNetwork {
    network: Network,
    solver: Solver,
}

impl SupplyNetwork {
    /// Builds the fixed structure: validates the data, merges ideal joints, finds which parts
    /// are fed, orders and factors the pattern symbolically. Error keys name the offending
    /// item, e.g. `substations[2].internal_ohm`.
    pub fn new(conductors: &[Conductor], links: &[Link], substations: &[Substation]) -> Result<SupplyNetwork> {
        SupplyNetwork::with_earth(conductors, links, substations, &Earth::default())
    }

    /// [`new`](Self::new) with the return circuit's connection to earth (leakage of the
    /// returns, substations' earthing, voltage limiters). Where a part of the network is
    /// connected to earth, earth is its reference (potential 0).
    pub fn with_earth(
        conductors: &[Conductor],
        links: &[Link],
        substations: &[Substation],
        earth: &Earth,
    ) -> Result<SupplyNetwork> {
        let network = Network::with_earth(conductors, links, substations, earth)?;
        let solver = Solver::new(&network);
        Ok(SupplyNetwork { network, solver })
    }

    /// Solves the load flow for this step's loads (vehicles, wayside stores). Warm-started
    /// from the previous step: the same index is the same load. On failure the error says
    /// which load and why, or why no state carries the loads; [`SolveError::to_error`]
    /// names them.
    pub fn solve(&mut self, loads: &[TrainLoad]) -> std::result::Result<&Solution, SolveError> {
        self.solver.solve(&self.network, loads)
    }

    /// The last successful solution.
    pub fn solution(&self) -> &Solution {
        self.solver.solution()
    }

    /// Solver counters.
    pub fn stats(&self) -> SolverStats {
        self.solver.stats()
    }

    /// Forgets the warm start: the next solve starts from the no-load state.
    pub fn reset(&mut self) {
        self.solver.reset();
    }

    /// Contact and return potentials (V) at a point after the last successful solve, relative
    /// to the reference rail of its part of the network (the return at its first in-service
    /// substation). The rail potential is the return value. (0, 0) for unfed parts and for
    /// positions outside the network.
    pub fn potential_at(&self, p: Position) -> (f64, f64) {
        self.solver.potential_at(&self.network, p)
    }

    /// The return's profile along span `span` of [`spans`](Self::spans) after the last
    /// successful solve, stretch by stretch between its nodes (its ends and the vehicles on
    /// it), in order, into `out` (cleared first): the rail potentials
    /// [`potential_at`](Self::potential_at) gives.
    pub fn span_rail_stretches(&self, span: usize, out: &mut Vec<RailStretch>) {
        self.solver.span_stretches(&self.network, span, out);
    }

    /// The spans of [`spans`](Self::spans) with a node of their return (an end or a vehicle)
    /// whose rail potential after the last successful solve lies outside `within[s]` (V, one
    /// per span), ascending, into `out` (cleared first): cheaper than their nodes.
    pub fn spans_with_rail_outside(&self, within: &[(f64, f64)], out: &mut Vec<u32>) {
        self.solver.spans_outside(&self.network, within, out)
    }

    /// The nodes of span `span`'s return after the last successful solve (its ends and the
    /// vehicles on it, in order: the ends of
    /// [`span_rail_stretches`](Self::span_rail_stretches)' stretches) as (m from the
    /// conductor's start, rail potential in V), into `out` (cleared first). Cheaper than the
    /// stretches; [`Chords`] bound the profile between two of them.
    pub fn span_rail_nodes(&self, span: usize, out: &mut Vec<(f64, f64)>) {
        self.solver.span_nodes(&self.network, span, out)
    }

    /// γ = √(r g) of the return along span `span` (1/m; 0 where it is ideal or does not
    /// leak): a stretch of it whose [`RailStretch::gamma_per_m`] is not 0 has this one.
    pub fn span_rail_gamma_per_m(&self, span: usize) -> f64 {
        self.solver.span_gamma(&self.network, span)
    }

    /// Whether anything connects a return to earth (leakage, an earthing, a limiter): then
    /// rail potentials are against earth.
    pub fn is_earthed(&self) -> bool {
        self.network.earthed
    }

    /// Every span (the stretch of a conductor between two consecutive fixed points: ends,
    /// link ends, substations) as (conductor, from_m, to_m, contact is an ideal joint).
    pub fn spans(&self) -> Vec<(usize, f64, f64, bool)> {
        let net = &self.network;
        net.spans
            .iter()
            .map(|s| {
                let a = s.a as usize;
                (s.conductor as usize, net.points[a].offset_m, net.points[a + 1].offset_m, s.ideal.contact())
            })
            .collect()
    }

    /// After the last successful solve: the largest |contact current| along each span of
    /// [`spans`](Self::spans) into `spans_a`, and each link's |contact current| into
    /// `links_a` (A; 0 for an ideal contact joint, whose current the potentials do not tell).
    pub fn contact_currents(&self, spans_a: &mut [f64], links_a: &mut [f64]) {
        self.solver.contact_currents(&self.network, spans_a, links_a);
    }

    /// Number of links.
    pub fn link_count(&self) -> usize {
        self.network.links.len()
    }

    /// Puts a substation in or out of service (rebuilds the fixed structure and starts the
    /// solver cold, its counters kept; not for every step).
    pub fn set_in_service(&mut self, substation: usize, in_service: bool) -> Result<()> {
        self.network = self.network.with_in_service(substation, in_service)?;
        self.solver = self.solver.renewed(&self.network);
        Ok(())
    }

    /// The fixed structure.
    pub fn network(&self) -> &Network {
        &self.network
    }

    /// Number of conductors.
    pub fn conductor_count(&self) -> usize {
        self.network.conductor_count()
    }

    /// Number of substations.
    pub fn substation_count(&self) -> usize {
        self.network.substation_count()
    }

    /// Unknowns in the condensed fixed system and strictly lower entries of its factor.
    pub fn fixed_system_size(&self) -> (usize, usize) {
        self.network.fixed_system_size()
    }

    /// Whether a vehicle on this conductor can be fed (its contact and its return reach an
    /// in-service substation).
    pub fn is_supplied(&self, conductor: usize) -> bool {
        self.network.is_supplied(conductor)
    }
}
