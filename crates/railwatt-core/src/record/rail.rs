//! The rail potential and the stray current, kept over every step where the return is
//! connected to earth (`docs/return-circuit.md`):
//! - the rail potential at positions along every track (every `step_m` and at every node
//!   of the network): its extremes over the run (`rail_potential.parquet`), and each time
//!   it stays above the long-term limit, the episode's duration and peak against the limit
//!   for that duration (EN 50122-1 for DC, or the scenario's);
//! - the stray current (what leaves the rails for earth): its mean and largest, per track
//!   and per metre, the stray charge per km and day, and the substations' drainage.

use std::collections::BTreeMap;

use serde::Serialize;

use super::columns::{RailPotentialTable, Staged, StrayCurrentColumns, StrayCurrentRow};
use crate::build::Simulation;
use crate::supply::{Chords, RailStretch, Solution, SupplyNetwork};

/// The exceedances kept in the summary: the worst by peak over limit.
pub const MAX_LISTED_EXCEEDANCES: usize = 100;

/// Positions per block: a block is evaluated in a step only when its bounds could move its
/// extremes or its episodes.
const BLOCK: usize = 16;

/// One time the rail potential at a position stayed above the long-term limit for longer
/// than the limit of that duration allows.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Exceedance {
    pub track: String,
    pub s_m: f64,
    /// When it rose above the long-term limit (s, the start of that step).
    pub start_s: f64,
    /// How long it stayed above (s, whole steps).
    pub duration_s: f64,
    /// Its largest |rail potential| then (V).
    pub peak_v: f64,
    /// The limit for that duration (V).
    pub limit_v: f64,
}

/// A limit by duration.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct DurationLimit {
    /// The exposure's duration (s; null for the long-term limit).
    pub duration_s: Option<f64>,
    pub limit_v: f64,
}

/// Where an extreme of the rail potential was.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RailAt {
    pub track: String,
    pub s_m: f64,
    pub time_s: f64,
}

/// The rail potential over the run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RailPotentialSummary {
    /// Spacing of the positions along each track (m); every node is a position too.
    pub step_m: f64,
    pub min_v: f64,
    pub min_at: Option<RailAt>,
    pub max_v: f64,
    pub max_at: Option<RailAt>,
    pub limits: Vec<DurationLimit>,
    /// The time step (s): no exposure shorter than it can be told from the steps, so the
    /// limits of shorter durations are never the ones applied.
    pub shortest_assessable_s: f64,
    /// Every position's exceedances, counted.
    pub exceedance_count: u64,
    /// The worst of them ([`MAX_LISTED_EXCEEDANCES`] at most), worst first.
    pub exceedances: Vec<Exceedance>,
}

/// One track's stray current.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TrackStray {
    /// Length of its leaking return (m).
    pub length_m: f64,
    pub mean_a: f64,
    /// The mean over its length (mA/m).
    pub mean_ma_per_m: f64,
    /// Stray charge per km of it over a day of this run's traffic (A·h/km/day).
    pub ah_per_km_per_day: f64,
}

/// The stray current over the run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StrayCurrentSummary {
    /// Length of every leaking return (m).
    pub length_m: f64,
    pub mean_a: f64,
    pub max_a: f64,
    /// ∫ stray current dt (A·h).
    pub charge_ah: f64,
    pub mean_ma_per_m: f64,
    pub ah_per_km_per_day: f64,
    pub tracks: BTreeMap<String, TrackStray>,
    /// Per earthed or diode-earthed substation: its mean earthing current (A, < 0 while
    /// it drains current from earth into the rails).
    pub drainage_mean_a: BTreeMap<String, f64>,
}

/// What a run keeps of the return circuit: the tables and the summaries (empty and none
/// without an earth connection).
#[derive(Debug, Clone, Default)]
pub struct RailResults {
    pub table: RailPotentialTable,
    pub stray_rows: StrayCurrentColumns,
    pub rail: Option<RailPotentialSummary>,
    pub stray: Option<StrayCurrentSummary>,
}

/// Per position: this step's potential, the extremes and the open episode.
#[derive(Debug, Clone, Default)]
struct Positions {
    /// Per block of positions (along one span of the network), its positions:
    /// `first[b]..first[b + 1]`.
    first: Vec<usize>,
    /// Per span of the network, its blocks `span_blocks[s]..span_blocks[s + 1]`.
    span_blocks: Vec<usize>,
    /// Per block, where it lies and what decides whether it is evaluated.
    blocks: Vec<Block>,
    /// Per span, a range (V) within which none of its blocks' potentials change anything:
    /// the intersection of their quiet ranges, narrowed by what covers the rounding of the
    /// stretches' evaluations, and empty unless it holds 0. Where it is positive a span's
    /// profile is convex, where negative concave: it never leaves its nodes' potentials and
    /// 0, so that a span whose nodes lie within it is not read block by block.
    span_quiet_v: Vec<(f64, f64)>,
    /// This step's evaluated blocks (their potentials are in `now_v`), ascending, each with
    /// whether its range passed below and above its quiet range and beyond the long-term
    /// limit; and the spans they lie in.
    evaluated: Vec<(u32, [bool; 3])>,
    evaluated_spans: Vec<u32>,
    /// Per position, e^{±γ·(its distance from its block's start)}, γ its span's
    /// ([`SupplyNetwork::span_rail_gamma_per_m`]): a stretch's exponentials there, by
    /// products.
    up: Vec<f64>,
    down: Vec<f64>,
    offset_m: Vec<f64>,
    track: Vec<u32>,
    s_m: Vec<f64>,
    now_v: Vec<f64>,
    min_v: Vec<f64>,
    max_v: Vec<f64>,
    min_t: Vec<f64>,
    max_t: Vec<f64>,
    /// Start of the episode above the long-term limit (s; NaN when none) and its peak.
    since_s: Vec<f64>,
    peak_v: Vec<f64>,
}

impl Positions {
    /// Block `b` of span `s` is evaluated this step, its range `lo..hi` (V) not within its
    /// quiet range: its positions. Whether it passed the long-term limit `lt` is kept too.
    fn mark_evaluated(&mut self, s: usize, b: usize, (lo, hi): (f64, f64), lt: f64) -> std::ops::Range<usize> {
        if self.evaluated_spans.last() != Some(&(s as u32)) {
            self.evaluated_spans.push(s as u32);
        }
        let quiet = self.blocks[b].quiet_v;
        self.evaluated.push((b as u32, [lo < quiet.0, hi > quiet.1, lo < -lt || hi > lt]));
        self.first[b]..self.first[b + 1]
    }

    /// Span `s`'s blocks that its stretches' `chords` (in order) do not keep within their
    /// quiet ranges, ascending, into `loud` (cleared first).
    fn loud_blocks(&self, s: usize, nodes: &[(f64, f64)], chords: &[Chords], loud: &mut Vec<u32>) {
        loud.clear();
        let (mut b, end) = (self.span_blocks[s], self.span_blocks[s + 1]);
        for (c, &(x1, _)) in chords.iter().zip(&nodes[1..]) {
            let whole = c.whole_v();
            // The blocks that meet this stretch, from the first not yet done; by the chords
            // only where the stretch's whole range is not within the block's quiet range.
            while b < end {
                let blk = &self.blocks[b];
                let quiet = within(whole, blk.quiet_v) || within(c.bounds_v(blk.from_m, blk.to_m), blk.quiet_v);
                if !quiet && loud.last() != Some(&(b as u32)) {
                    loud.push(b as u32);
                }
                if blk.to_m > x1 {
                    // It goes on into the next stretch.
                    break;
                }
                b += 1;
            }
        }
    }
}

/// A block of positions along one span.
#[derive(Debug, Clone, Copy)]
struct Block {
    /// Its first position and the next block's (or its span's last position), m from the
    /// conductor's start: its positions lie in between.
    from_m: f64,
    to_m: f64,
    /// e^{±γ·(to_m − from_m)}.
    grow: f64,
    shrink: f64,
    /// The range (V) within which its potentials change nothing: the largest of its
    /// positions' lowest potentials to the least of their highest, within the long-term
    /// limit; empty while an episode is open. A block whose range this step lies within it
    /// is not evaluated.
    quiet_v: (f64, f64),
    /// The largest of its positions' lowest potentials and the least of their highest (V),
    /// as they were when it was last evaluated.
    extremes_v: (f64, f64),
    /// An episode above the long-term limit is open at one of its positions.
    open: bool,
}

/// What the recorder keeps of the return circuit.
#[derive(Debug, Clone, Default)]
pub struct RailRecorder {
    active: bool,
    step_m: f64,
    dt_s: f64,
    limits: Vec<(f64, f64)>,
    long_term_v: f64,
    pos: Positions,
    /// This step's spans with a node outside their quiet range; of the span being read, its
    /// nodes and its stretches' chords, its blocks that those leave outside their quiet
    /// ranges, and its stretches.
    outside: Vec<u32>,
    nodes: Vec<(f64, f64)>,
    chords: Vec<Chords>,
    loud: Vec<u32>,
    stretches: Vec<RailStretch>,
    /// e^{γ(x − x0)} at the block's start, per stretch that meets it (from the block's
    /// first one).
    block_exp: Vec<f64>,
    exceedances: Vec<(f64, usize, f64, f64, f64, f64)>,
    exceedance_count: u64,
    seen_step: bool,
    time_s: f64,
    stray_as: f64,
    stray_max_a: f64,
    conductor_stray_as: Vec<f64>,
    earthing_as: Vec<f64>,
    solved_s: f64,
    /// The tracks whose return leaks (`track_ids` indices, ascending), each conductor's
    /// entry among them (`u32::MAX` where it does not leak), this step's sums per entry,
    /// and the recorded rows of the stray current per track.
    stray_tracks: Vec<u32>,
    conductor_stray_track: Vec<u32>,
    track_stray_a: Vec<f64>,
    stray_rows: Staged<StrayCurrentColumns>,
}

impl RailRecorder {
    /// Kept only where the simulation's supply connects a return to earth.
    pub fn new(sim: &Simulation) -> RailRecorder {
        let Some(el) = sim.electrical.as_ref().filter(|e| e.network.is_earthed()) else {
            return RailRecorder::default();
        };
        let mut pos = Positions { first: vec![0], span_blocks: vec![0], ..Default::default() };
        let spans = el.network.spans();
        for (s, &(k, from_m, to_m, _)) in spans.iter().enumerate() {
            let place = el.map.conductors[k];
            let last = s + 1 == spans.len() || spans[s + 1].0 != k;
            // Track positions at multiples of the spacing, and the span's start (its end is
            // the next span's start; the conductor's end is its last span's).
            let mut xs = vec![from_m];
            let mut j = ((place.from_m + from_m) / el.rail.step_m).ceil() as i64;
            while (j as f64) * el.rail.step_m - place.from_m < to_m {
                xs.push(j as f64 * el.rail.step_m - place.from_m);
                j += 1;
            }
            if last {
                xs.push(to_m);
            }
            xs.dedup_by(|a, b| (*a - *b).abs() < 1e-6);
            let gamma = el.network.span_rail_gamma_per_m(s);
            for (i, block) in xs.chunks(BLOCK).enumerate() {
                let b0 = block[0].clamp(from_m, to_m);
                for &x in block {
                    let x_in = x.clamp(from_m, to_m);
                    pos.offset_m.push(x_in);
                    pos.up.push((gamma * (x_in - b0)).exp());
                    pos.down.push((-gamma * (x_in - b0)).exp());
                    pos.track.push(place.track as u32);
                    pos.s_m.push(place.from_m + x);
                }
                let b1 = xs.get((i + 1) * BLOCK).unwrap_or(&xs[xs.len() - 1]).clamp(from_m, to_m);
                pos.blocks.push(Block {
                    from_m: b0,
                    to_m: b1,
                    grow: (gamma * (b1 - b0)).exp(),
                    shrink: (-gamma * (b1 - b0)).exp(),
                    quiet_v: EMPTY,
                    extremes_v: EMPTY,
                    open: false,
                });
                pos.first.push(pos.offset_m.len());
            }
            pos.span_blocks.push(pos.first.len() - 1);
        }
        pos.span_quiet_v = vec![EMPTY; spans.len()];
        let n = pos.offset_m.len();
        pos.now_v = vec![0.0; n];
        pos.min_v = vec![f64::INFINITY; n];
        pos.max_v = vec![f64::NEG_INFINITY; n];
        pos.min_t = vec![0.0; n];
        pos.max_t = vec![0.0; n];
        pos.since_s = vec![f64::NAN; n];
        pos.peak_v = vec![0.0; n];
        let leaks = |k: usize| el.network.network().return_earth_s_per_m(k) > 0.0;
        let mut stray_tracks: Vec<u32> =
            (0..el.map.conductors.len()).filter(|&k| leaks(k)).map(|k| el.map.conductors[k].track as u32).collect();
        stray_tracks.sort_unstable();
        stray_tracks.dedup();
        let conductor_stray_track = (0..el.map.conductors.len())
            .map(|k| match leaks(k) {
                true => stray_tracks.binary_search(&(el.map.conductors[k].track as u32)).map_or(u32::MAX, |e| e as u32),
                false => u32::MAX,
            })
            .collect();
        RailRecorder {
            active: true,
            track_stray_a: vec![0.0; stray_tracks.len()],
            stray_tracks,
            conductor_stray_track,
            step_m: el.rail.step_m,
            dt_s: sim.dt_s,
            long_term_v: el.rail.limits.last().map_or(f64::INFINITY, |l| l.1),
            limits: el.rail.limits.clone(),
            pos,
            conductor_stray_as: vec![0.0; el.map.conductors.len()],
            earthing_as: vec![0.0; el.substation_ids.len()],
            ..Default::default()
        }
    }

    /// This step's rail potentials at the positions of every block whose range could
    /// move its extremes or episodes, after the solve.
    pub fn supply_network(&mut self, network: &SupplyNetwork) {
        if !self.active {
            return;
        }
        self.pos.evaluated.clear();
        self.pos.evaluated_spans.clear();
        // The spans with a node outside their quiet range first (no node fetched), then
        // their blocks' chords; only the blocks those leave outside their quiet ranges by
        // their stretches' exact range.
        network.spans_with_rail_outside(&self.pos.span_quiet_v, &mut self.outside);
        for e in 0..self.outside.len() {
            let s = self.outside[e] as usize;
            network.span_rail_nodes(s, &mut self.nodes);
            self.chords.clear();
            self.chords.extend(self.nodes.windows(2).map(|w| Chords::new(w[0], w[1])));
            self.pos.loud_blocks(s, &self.nodes, &self.chords, &mut self.loud);
            if self.loud.is_empty() {
                continue;
            }
            network.span_rail_stretches(s, &mut self.stretches);
            let mut k = 0;
            while k < self.loud.len() {
                // A run of consecutive blocks, read in one pass.
                let first = self.loud[k] as usize;
                let mut end = first + 1;
                while k + 1 < self.loud.len() && self.loud[k + 1] as usize == end {
                    (k, end) = (k + 1, end + 1);
                }
                self.read_blocks(s, first..end);
                k += 1;
            }
        }
    }

    /// Blocks `run` of span `s` from its stretches: each one's range, and where it is not
    /// quiet its positions.
    fn read_blocks(&mut self, s: usize, run: std::ops::Range<usize>) {
        let (lt, p, st, block_exp) = (self.long_term_v, &mut self.pos, &self.stretches, &mut self.block_exp);
        let (mut b, end) = (run.start, run.end);
        // The first stretch that meets the block and, when the previous block lay on it,
        // its e^{γ(x − x0)}, inverse and potential at the block's start.
        let (mut j, mut carried) = (0, None);
        while b < end {
            let blk = p.blocks[b];
            while j + 1 < st.len() && st[j].x1_m <= blk.from_m {
                (j, carried) = (j + 1, None);
            }
            let t = &st[j];
            if let Some(start) = carried.filter(|_| t.x1_m >= blk.to_m) {
                // A run of blocks inside one stretch, from the previous block's end:
                // products only.
                let inside = |blk: &Block| (t.x1_m > blk.from_m || j + 1 == st.len()) && t.x1_m >= blk.to_m;
                let (mut e0, mut e0_inv, mut v0) = start;
                while b < end && inside(&p.blocks[b]) {
                    let blk = &p.blocks[b];
                    let (e1, e1_inv) = (e0 * blk.grow, e0_inv * blk.shrink);
                    let v1 = t.at_exps(e1, e1_inv);
                    let (lo, hi) = t.range_between((e0, v0), (e1, v1));
                    if lo < blk.quiet_v.0 || hi > blk.quiet_v.1 {
                        let (a, c) = t.coefficients(e0, e0_inv);
                        let r = p.mark_evaluated(s, b, (lo, hi), lt);
                        for ((v, up), down) in p.now_v[r.clone()].iter_mut().zip(&p.up[r.clone()]).zip(&p.down[r]) {
                            *v = a * up + c * down;
                        }
                    }
                    (e0, e0_inv, v0, b) = (e1, e1_inv, v1, b + 1);
                }
                carried = Some((e0, e0_inv, v0));
                continue;
            }
            let first = j;
            let ((lo, hi), next) = block_parts(st, j, blk.from_m, blk.to_m, blk.grow, block_exp);
            (j, carried) = next;
            if lo < blk.quiet_v.0 || hi > blk.quiet_v.1 {
                let r = p.mark_evaluated(s, b, (lo, hi), lt);
                let exps = (&p.up[r.clone()], &p.down[r.clone()]);
                evaluate_block(&mut p.now_v[r.clone()], &p.offset_m[r], exps, &st[first..], block_exp)
            }
            b += 1;
        }
    }

    /// The step's extremes, episodes and stray current; its rows of the stray current
    /// table when `record`.
    pub fn end_step(&mut self, time_s: f64, solution: Option<&Solution>, record: bool) {
        let Some(sol) = solution.filter(|_| self.active) else { return };
        if record {
            self.record_stray(time_s, sol);
        }
        let dt = self.dt_s;
        let start = time_s - dt;
        self.seen_step = true;
        self.time_s = time_s;
        self.solved_s += dt;
        self.stray_as += sol.stray_current_a * dt;
        self.stray_max_a = self.stray_max_a.max(sol.stray_current_a);
        for (acc, s) in self.conductor_stray_as.iter_mut().zip(&sol.conductor_stray_a) {
            *acc += s * dt;
        }
        for (acc, s) in self.earthing_as.iter_mut().zip(&sol.substations) {
            *acc += s.earthing_current_a * dt;
        }
        for e in 0..self.pos.evaluated.len() {
            let (b, sides) = self.pos.evaluated[e];
            self.fold_block(b as usize, sides, time_s, start);
        }
        self.update_span_quiet();
    }

    /// Block `b`'s potentials of the step from `start_s` to `time_s` into its positions'
    /// extremes and episodes, and its quiet range from them. Only the `sides` (below, above)
    /// where its range left its quiet range can move an extreme.
    fn fold_block(&mut self, b: usize, [below, above, beyond]: [bool; 3], time_s: f64, start_s: f64) {
        let (lt, p) = (self.long_term_v, &mut self.pos);
        let r = p.first[b]..p.first[b + 1];
        let now = &p.now_v[r.clone()];
        let lows = (&mut p.min_v[r.clone()], &mut p.min_t[r.clone()]);
        let highs = (&mut p.max_v[r.clone()], &mut p.max_t[r.clone()]);
        let (mut ceiling, mut floor) = p.blocks[b].extremes_v;
        if below {
            ceiling = fold_side(now, lows, time_s, |v, m| v < m, (f64::NEG_INFINITY, |a, m| if m > a { m } else { a }));
        }
        if above {
            floor = fold_side(now, highs, time_s, |v, m| v > m, (f64::INFINITY, |a, m| if m < a { m } else { a }));
        }
        // An episode opens only where the range passed the long-term limit.
        let episodes = p.blocks[b].open || (beyond && now.iter().any(|v| v.abs() > lt));
        let open = episodes && self.fold_episodes(r, start_s) > 0;
        let blk = &mut self.pos.blocks[b];
        (blk.extremes_v, blk.open) = ((ceiling, floor), open);
        blk.quiet_v = if open { EMPTY } else { (ceiling.max(-lt), floor.min(lt)) };
    }

    /// The episodes at positions `r` of the step from `start_s`: opened, their peaks, and
    /// closed (an exceedance where they were too long); how many are open.
    fn fold_episodes(&mut self, r: std::ops::Range<usize>, start_s: f64) -> usize {
        let mut open = 0;
        for q in r {
            let p = &mut self.pos;
            let v = p.now_v[q];
            if v.abs() > self.long_term_v {
                if p.since_s[q].is_nan() {
                    p.since_s[q] = start_s;
                    p.peak_v[q] = 0.0;
                }
                p.peak_v[q] = p.peak_v[q].max(v.abs());
                open += 1;
            } else if !p.since_s[q].is_nan() {
                self.close(q, start_s);
            }
        }
        open
    }

    /// The quiet ranges of the spans whose blocks were evaluated this step.
    fn update_span_quiet(&mut self) {
        let p = &mut self.pos;
        for &s in &p.evaluated_spans {
            let blocks = &p.blocks[p.span_blocks[s as usize]..p.span_blocks[s as usize + 1]];
            let (lo, hi) = blocks
                .iter()
                .fold((f64::NEG_INFINITY, f64::INFINITY), |(lo, hi), b| (lo.max(b.quiet_v.0), hi.min(b.quiet_v.1)));
            // Nodes within it have their stretches' margins (2e-11 of their |potential| at
            // most, as [`Chords`]) within the intersection.
            let margin = 2e-11 * lo.abs().max(hi.abs());
            let (lo, hi) = (lo + margin, hi - margin);
            p.span_quiet_v[s as usize] = if lo <= 0.0 && hi >= 0.0 { (lo, hi) } else { EMPTY };
        }
    }

    /// This step's stray current per leaking track, as rows.
    fn record_stray(&mut self, time_s: f64, sol: &Solution) {
        self.track_stray_a.fill(0.0);
        for (&e, &a) in self.conductor_stray_track.iter().zip(&sol.conductor_stray_a) {
            if let Some(sum) = self.track_stray_a.get_mut(e as usize) {
                *sum += a;
            }
        }
        for (&track_index, &stray_current_a) in self.stray_tracks.iter().zip(&self.track_stray_a) {
            self.stray_rows.push(StrayCurrentRow { time_s, track_index, stray_current_a });
        }
    }

    /// Ends position `q`'s episode at `end_s`: an exceedance when its peak is above the
    /// limit for its duration (the limit of the shortest tabled duration at least as long:
    /// the lower of the two around it).
    fn close(&mut self, q: usize, end_s: f64) {
        let p = &mut self.pos;
        let (since, peak) = (p.since_s[q], p.peak_v[q]);
        p.since_s[q] = f64::NAN;
        let duration = end_s - since;
        let limit = self.limits.iter().find(|l| l.0 >= duration * (1.0 - 1e-9)).map_or(self.long_term_v, |l| l.1);
        if peak > limit {
            self.exceedance_count += 1;
            self.exceedances.push((peak / limit, q, since, duration, peak, limit));
            if self.exceedances.len() > 2 * MAX_LISTED_EXCEEDANCES {
                self.keep_worst();
            }
        }
    }

    fn keep_worst(&mut self) {
        self.exceedances.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.2.total_cmp(&b.2)));
        self.exceedances.truncate(MAX_LISTED_EXCEEDANCES);
    }

    /// Closes the episodes still open at the end of the run.
    fn finish(&mut self) {
        for q in 0..self.pos.since_s.len() {
            if !self.pos.since_s[q].is_nan() {
                self.close(q, self.time_s);
            }
        }
        self.keep_worst();
    }

    /// The table of extremes, the summaries (none without an earth connection).
    pub fn results(mut self, sim: &Simulation, track_ids: &[String]) -> RailResults {
        if !self.active || !self.seen_step {
            return RailResults::default();
        }
        self.finish();
        let p = &self.pos;
        let table = RailPotentialTable {
            track_index: p.track.clone(),
            s_m: p.s_m.clone(),
            min_v: p.min_v.clone(),
            max_v: p.max_v.clone(),
        };
        let at = |q: usize, t: f64| RailAt { track: track_ids[p.track[q] as usize].clone(), s_m: p.s_m[q], time_s: t };
        let qmin = (0..p.min_v.len()).min_by(|&a, &b| p.min_v[a].total_cmp(&p.min_v[b]));
        let qmax = (0..p.max_v.len()).max_by(|&a, &b| p.max_v[a].total_cmp(&p.max_v[b]));
        let rail = RailPotentialSummary {
            step_m: self.step_m,
            min_v: qmin.map_or(0.0, |q| p.min_v[q]),
            min_at: qmin.map(|q| at(q, p.min_t[q])),
            max_v: qmax.map_or(0.0, |q| p.max_v[q]),
            max_at: qmax.map(|q| at(q, p.max_t[q])),
            limits: self
                .limits
                .iter()
                .map(|&(d, v)| DurationLimit { duration_s: d.is_finite().then_some(d), limit_v: v })
                .collect(),
            shortest_assessable_s: self.dt_s,
            exceedance_count: self.exceedance_count,
            exceedances: self
                .exceedances
                .iter()
                .map(|&(_, q, start_s, duration_s, peak_v, limit_v)| Exceedance {
                    track: track_ids[p.track[q] as usize].clone(),
                    s_m: p.s_m[q],
                    start_s,
                    duration_s,
                    peak_v,
                    limit_v,
                })
                .collect(),
        };
        let stray = Some(self.stray(sim, track_ids));
        RailResults { table, stray_rows: self.stray_rows.finish(), rail: Some(rail), stray }
    }

    fn stray(&self, sim: &Simulation, track_ids: &[String]) -> StrayCurrentSummary {
        let el = sim.electrical.as_ref().expect("active only with a supply");
        let t = self.solved_s.max(f64::MIN_POSITIVE);
        let leak = &el.network.network();
        let per_day = 86_400.0 / t;
        let figures = |length_m: f64, amp_s: f64| {
            let mean_a = amp_s / t;
            let per_m = |x: f64| if length_m > 0.0 { x / length_m } else { 0.0 };
            (mean_a, 1e3 * per_m(mean_a), 1e3 * per_m(amp_s / 3600.0) * per_day)
        };
        let mut tracks: BTreeMap<String, (f64, f64)> = BTreeMap::new();
        for (k, place) in el.map.conductors.iter().enumerate() {
            if leak.return_earth_s_per_m(k) > 0.0 {
                let e = tracks.entry(track_ids[place.track].clone()).or_default();
                e.0 += place.to_m - place.from_m;
                e.1 += self.conductor_stray_as[k];
            }
        }
        let length_m: f64 = tracks.values().map(|v| v.0).sum();
        let (mean_a, mean_ma_per_m, ah_per_km_per_day) = figures(length_m, self.stray_as);
        StrayCurrentSummary {
            length_m,
            mean_a,
            max_a: self.stray_max_a,
            charge_ah: self.stray_as / 3600.0,
            mean_ma_per_m,
            ah_per_km_per_day,
            tracks: tracks
                .into_iter()
                .map(|(id, (len, amp_s))| {
                    let (mean_a, mean_ma_per_m, ah_per_km_per_day) = figures(len, amp_s);
                    (id, TrackStray { length_m: len, mean_a, mean_ma_per_m, ah_per_km_per_day })
                })
                .collect(),
            drainage_mean_a: el
                .substation_ids
                .iter()
                .enumerate()
                .filter(|&(s, _)| leak.is_earthed_substation(s))
                .map(|(s, id)| (id.clone(), self.earthing_as[s] / t))
                .collect(),
        }
    }
}

/// One side of a block's extremes: each position's `now` potential where it `passes` its
/// extreme so far (`extremes`, with their times) becomes it at `time_s`; the `fold` (max or
/// min, from its `identity`) of the extremes after, by comparisons (no extreme is NaN: a NaN
/// potential passes none).
fn fold_side(
    now: &[f64],
    (extremes, times): (&mut [f64], &mut [f64]),
    time_s: f64,
    passes: impl Fn(f64, f64) -> bool,
    (identity, fold): (f64, impl Fn(f64, f64) -> f64),
) -> f64 {
    let mut folded = identity;
    for ((&v, m), t) in now.iter().zip(extremes.iter_mut()).zip(times.iter_mut()) {
        if passes(v, *m) {
            (*m, *t) = (v, time_s);
        }
        folded = fold(folded, *m);
    }
    folded
}

/// A quiet range nothing lies within.
const EMPTY: (f64, f64) = (f64::INFINITY, f64::NEG_INFINITY);

/// Whether `range` (V) lies within `quiet`.
#[inline]
fn within((lo, hi): (f64, f64), quiet: (f64, f64)) -> bool {
    lo >= quiet.0 && hi <= quiet.1
}

/// The range (V) over block `b0..b1` (whose e^{γ·length} is `grow`) of the stretches
/// from `j` on that meet it, their e^{γ(x − x0)} at `b0` into `block_exp`; and the
/// stretch that meets the next block first with, when it continues, its exponential,
/// inverse and potential at `b1`.
#[allow(clippy::type_complexity)]
fn block_parts(
    st: &[RailStretch],
    j: usize,
    b0: f64,
    b1: f64,
    grow: f64,
    block_exp: &mut Vec<f64>,
) -> ((f64, f64), (usize, Option<(f64, f64, f64)>)) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    block_exp.clear();
    for (k, t) in st.iter().enumerate().skip(j) {
        let ends = t.x1_m >= b1 || k + 1 == st.len();
        if t.gamma_per_m() == 0.0 {
            let (l, h) = t.range_v(b0.max(t.x0_m), b1.min(t.x1_m));
            (lo, hi) = (lo.min(l), hi.max(h));
            block_exp.push(f64::NAN);
            if ends {
                return ((lo, hi), (k, None));
            }
            continue;
        }
        let e0 = (t.gamma_per_m() * (b0 - t.x0_m)).exp();
        let e1 = e0 * grow;
        block_exp.push(e0);
        // The part's ends: the stretch's nodes where they lie inside the block.
        let a = if t.x0_m > b0 { (1.0, t.v0) } else { (e0, t.at_exp(e0)) };
        let (z, next) = if t.x1_m < b1 {
            ((t.exp_theta(), t.v1), None)
        } else {
            let v1 = t.at_exp(e1);
            ((e1, v1), Some((e1, 1.0 / e1, v1)))
        };
        let (l, h) = t.range_between(a, z);
        (lo, hi) = (lo.min(l), hi.max(h));
        if ends {
            return ((lo, hi), (k, next));
        }
    }
    ((lo, hi), (st.len() - 1, None))
}

/// The potentials at a block's positions (`offsets_m`, with their `up` and `down`
/// exponentials) into `now_v`, from the stretches that meet it (`st`, from the first) and
/// their exponentials at its start (`block_exp`).
fn evaluate_block(
    now_v: &mut [f64],
    offsets_m: &[f64],
    (up, down): (&[f64], &[f64]),
    st: &[RailStretch],
    block_exp: &[f64],
) {
    // Each stretch's positions in one loop: those up to its end (the last's, the rest).
    let mut q = 0;
    for (i, (t, &e)) in st.iter().zip(block_exp).enumerate() {
        let n = match i + 1 == block_exp.len() {
            true => offsets_m.len(),
            false => q + offsets_m[q..].partition_point(|&x| x <= t.x1_m),
        };
        if t.gamma_per_m() > 0.0 {
            let (a, c) = t.coefficients(e, 1.0 / e);
            for ((v, u), d) in now_v[q..n].iter_mut().zip(&up[q..n]).zip(&down[q..n]) {
                *v = a * u + c * d;
            }
        } else {
            for (v, &x) in now_v[q..n].iter_mut().zip(&offsets_m[q..n]) {
                *v = t.potential_v(x);
            }
        }
        q = n;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A recorder of one span with one position, the limits (5 s: 300 V, 60 s: 150 V,
    /// long-term 120 V), steps of 1 s.
    fn one_position() -> RailRecorder {
        let mut r = RailRecorder {
            active: true,
            step_m: 10.0,
            dt_s: 1.0,
            limits: vec![(5.0, 300.0), (60.0, 150.0), (f64::INFINITY, 120.0)],
            long_term_v: 120.0,
            ..Default::default()
        };
        let p = &mut r.pos;
        (p.first, p.span_blocks) = (vec![0, 1], vec![0, 1]);
        let quiet_v = (f64::INFINITY, f64::NEG_INFINITY);
        p.blocks =
            vec![Block { from_m: 0.0, to_m: 0.0, grow: 1.0, shrink: 1.0, quiet_v, extremes_v: quiet_v, open: false }];
        (p.offset_m, p.track, p.s_m, p.now_v) = (vec![0.0], vec![0], vec![0.0], vec![0.0]);
        (p.min_v, p.max_v, p.min_t, p.max_t) = (vec![f64::INFINITY], vec![f64::NEG_INFINITY], vec![0.0], vec![0.0]);
        (p.since_s, p.peak_v) = (vec![f64::NAN], vec![0.0]);
        p.evaluated = vec![(0, [true, true, true])];
        p.span_quiet_v = vec![quiet_v];
        r
    }

    /// Runs the rail potentials `v` (one per 1 s step from t = 0).
    fn run(v: &[f64]) -> RailRecorder {
        let mut r = one_position();
        let sol = Solution::default();
        for (k, &x) in v.iter().enumerate() {
            r.pos.now_v[0] = x;
            r.end_step(k as f64 + 1.0, Some(&sol), false);
        }
        r.finish();
        r
    }

    #[test]
    fn an_episode_is_judged_by_its_duration() {
        // 4 s at up to 280 V: within the 5 s limit of 300 V.
        let r = run(&[50.0, 200.0, 280.0, 250.0, 130.0, 60.0, 10.0]);
        assert_eq!(r.exceedance_count, 0);
        // 6 s at up to 280 V: beyond 5 s, the 60 s limit of 150 V applies.
        let r = run(&[50.0, 200.0, 280.0, 250.0, 130.0, 140.0, 125.0, 60.0]);
        assert_eq!(r.exceedance_count, 1);
        let e = r.exceedances[0];
        assert_eq!((e.2, e.3, e.4, e.5), (1.0, 6.0, 280.0, 150.0), "start 1 s, 6 s long, 280 V against 150 V");
        // Negative potentials count by magnitude; an episode open at the end is closed there.
        let r = run(&[-10.0, -130.0, -125.0, -121.0]);
        assert_eq!(r.exceedance_count, 0, "3 s at 130 V is within 300 V");
        assert_eq!((r.pos.min_v[0], r.pos.max_v[0]), (-130.0, -10.0));
        let long: Vec<f64> = (0..400).map(|k| if k < 2 { 0.0 } else { -125.0 }).collect();
        let r = run(&long);
        assert_eq!(r.exceedance_count, 1);
        assert_eq!((r.exceedances[0].3, r.exceedances[0].5), (398.0, 120.0), "398 s: the long-term 120 V");
    }
}
