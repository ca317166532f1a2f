//! Sparse symmetric LDLᵀ factorisation with a symbolic structure computed once, in blocks
//! of two unknowns.
//!
//! The fixed part of the supply network (conductor ends, link ends, substation points) keeps
//! its sparsity pattern for the whole run, so the ordering (minimum degree) and the pattern of
//! L are computed when the network is built; each Newton iteration only refills the values
//! and refactors in O(flops of the pattern). No pivoting: the matrices are nodal Jacobians
//! (a Laplacian plus diagonal-like load terms) whose pivots stay away from zero on the
//! physically meaningful branch; a vanishing pivot is reported, never divided by.
//!
//! The unknowns go in pairs, a point's contact and return potentials wherever they are two
//! unknowns: every span couples the four potentials at its ends, so a pair's rows of L are
//! alike, and one 2×2 block of L takes the place of up to four entries with one index, its
//! products independent of each other (the processor overlaps them). An odd unknown left
//! over is paired with a pad: an unknown of the factor alone, with 1 on its diagonal and
//! nothing else, which a solve leaves at 0. The factorisation is the scalar LDLᵀ of the
//! order that takes each pair's two unknowns one after the other, computed block by block.
//!
//! The two halves are two types: [`LdlPattern`] (ordering-independent structure of L, built
//! once with the network, immutable) and [`LdlFactor`] (the values, refilled and factored by
//! the solver every Newton iteration).

use std::collections::BTreeSet;

/// Where a matrix entry lives in the factor's storage: a position of its entries (first a
/// sink for the entries that involve a grounded or inactive unknown, then the 2×2 blocks
/// below the diagonal, then the diagonal blocks), and whether the value is added twice (an
/// off-diagonal pair whose two unknowns are one, merged). A stamp is one addition, without
/// a branch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Slot {
    at: u32,
    twice: bool,
}

impl Slot {
    /// An entry that is dropped (its value goes to the sink, which nothing reads).
    pub(crate) const NONE: Slot = Slot { at: 0, twice: false };
}

/// The symbolic factorisation: the pattern of L's blocks for blocks numbered in elimination
/// order. Unknown `2b + m` is member m of block b.
#[derive(Debug, Clone, Default)]
pub(crate) struct LdlPattern {
    /// Blocks: the system's unknowns rounded up to pairs.
    nb: usize,
    /// The pad's number (`u32::MAX` without one: the unknowns are `2 nb`).
    pad: u32,
    /// Column structure of L: block rows `row_idx[col_ptr[j]..col_ptr[j+1]]` of block
    /// column j, sorted.
    col_ptr: Vec<u32>,
    row_idx: Vec<u32>,
    /// Row structure of L: for block row j, its blocks `rows[row_ptr[j]..row_ptr[j+1]]`, in
    /// the order `LdlFactor::factor` updates block column j from them.
    row_ptr: Vec<u32>,
    rows: Vec<RowEntry>,
    /// Where each update of the factorisation lands, in the order `LdlFactor::factor`
    /// makes them: for row j's block L[j,k] at p, the blocks of column k below it,
    /// `p + 1..col_ptr[k + 1]`, each subtract from this block of column j (counted from
    /// the column's first block).
    update_pos: Vec<u32>,
}

/// One block L[j,k] of block row j: where it is, its column, and the blocks of column k
/// below it (`p + 1..below_end`), which update column j.
#[derive(Debug, Clone, Copy, Default)]
struct RowEntry {
    p: u32,
    k: u32,
    below_end: u32,
}

/// Values per block: a 2×2 block row-major, `[m00, m01, m10, m11]` (a diagonal block keeps
/// its lower entry at `m10`; `m01` is unused).
const BLOCK: usize = 4;

/// The numeric half: a matrix with the pattern's structure, assembled, then factored in place.
#[derive(Debug, Clone, Default)]
pub(crate) struct LdlFactor {
    /// The sink, the blocks below the diagonal and the diagonal blocks (see [`Slot`]): A's
    /// on input, L's and D's after `factor`.
    entries: Vec<f64>,
    /// Values in the blocks below the diagonal.
    lower: usize,
    /// D⁻¹ per block after `factor`: `[i00, i10, i11]`.
    d_inv: Vec<[f64; 3]>,
    /// What every assembly starts from (`clear`): zeros and the pad's 1, then the stamps
    /// kept by `keep_as_base`.
    base: Vec<f64>,
    /// Negative pivots of the last successful `factor`: the matrix's negative eigenvalues
    /// (Sylvester's law of inertia), 0 when it is positive definite.
    negative: u32,
}

/// The symbolic factor of a graph's matrix (its edges; no `NONE`) in its elimination
/// order, with each unknown's new number (old -> new). `pairs` are the pairs of unknowns
/// to take together where both are still free (the rest are paired along the graph's
/// edges, then in order, an odd one with the pad). The blocks are ordered by minimum
/// degree, interleaved where that fills the factor no more than plain minimum degree does
/// (on the benchmarks' lines it fills exactly as much; see `minimum_degree`).
pub(crate) fn ordered_pattern(n: usize, edges: &[(u32, u32)], pairs: &[(u32, u32)]) -> (LdlPattern, Vec<u32>) {
    let (block_of, members) = pair_unknowns(n, edges, pairs);
    let nb = members.len();
    let block_edges: Vec<(u32, u32)> =
        edges.iter().map(|&(a, b)| (block_of[a as usize], block_of[b as usize])).filter(|&(a, b)| a != b).collect();
    let plain = pattern_in_order(nb, &block_edges, &minimum_degree(nb, &block_edges, false));
    let interleaved = pattern_in_order(nb, &block_edges, &minimum_degree(nb, &block_edges, true));
    let (mut pattern, new_block) = if interleaved.0.blocks() <= plain.0.blocks() { interleaved } else { plain };
    let mut new_of = vec![0u32; n];
    for (b, m) in members.iter().enumerate() {
        for (k, &old) in m.iter().enumerate() {
            let new = 2 * new_block[b] + k as u32;
            if old == u32::MAX {
                pattern.pad = new;
            } else {
                new_of[old as usize] = new;
            }
        }
    }
    (pattern, new_of)
}

/// Pairs the unknowns: each unknown's block, and each block's two members (`u32::MAX`
/// for the pad).
fn pair_unknowns(n: usize, edges: &[(u32, u32)], pairs: &[(u32, u32)]) -> (Vec<u32>, Vec<[u32; 2]>) {
    let mut block_of = vec![u32::MAX; n];
    let mut members: Vec<[u32; 2]> = Vec::with_capacity(n.div_ceil(2));
    let mut join = |a: u32, b: u32, block_of: &mut Vec<u32>| {
        let b_ok = b == u32::MAX || block_of[b as usize] == u32::MAX;
        if a != b && block_of[a as usize] == u32::MAX && b_ok {
            block_of[a as usize] = members.len() as u32;
            if b != u32::MAX {
                block_of[b as usize] = members.len() as u32;
            }
            members.push([a, b]);
        }
    };
    for &(a, b) in pairs.iter().chain(edges) {
        if (a as usize) < n && (b as usize) < n {
            join(a, b, &mut block_of);
        }
    }
    let left: Vec<u32> = (0..n as u32).filter(|&v| block_of[v as usize] == u32::MAX).collect();
    for two in left.chunks(2) {
        join(two[0], two.get(1).copied().unwrap_or(u32::MAX), &mut block_of);
    }
    (block_of, members)
}

/// The symbolic factor of a graph's matrix eliminated in the order `perm` (new -> old),
/// with each node's new number (old -> new).
pub(crate) fn pattern_in_order(n: usize, edges: &[(u32, u32)], perm: &[u32]) -> (LdlPattern, Vec<u32>) {
    let mut new_of = vec![0u32; n];
    for (new, &old) in perm.iter().enumerate() {
        new_of[old as usize] = new as u32;
    }
    let renumbered: Vec<(u32, u32)> = edges.iter().map(|&(a, b)| (new_of[a as usize], new_of[b as usize])).collect();
    (LdlPattern::new(n, &renumbered), new_of)
}

/// Minimum-degree ordering of a graph given by its edges; returns `perm` (new -> old).
/// Ties go to the lowest index, so the result is deterministic.
///
/// With `interleave`, a node that was no neighbour of the last one eliminated is preferred,
/// among those of at most one more than the least degree. Column j of the factor then
/// rarely reads column j − 1, so that the processor overlaps consecutive columns of the
/// factorisation and of the solve: on a line-shaped network plain minimum degree eliminates
/// from one end, every column waiting on the one before; interleaved it eliminates from
/// both ends at once, with half the critical path and, there, the same fill.
pub(crate) fn minimum_degree(n: usize, edges: &[(u32, u32)], interleave: bool) -> Vec<u32> {
    let mut adj: Vec<BTreeSet<u32>> = vec![BTreeSet::new(); n];
    for &(a, b) in edges {
        if a != b {
            adj[a as usize].insert(b);
            adj[b as usize].insert(a);
        }
    }
    let mut done = vec![false; n];
    let mut perm = Vec::with_capacity(n);
    let mut last_neighbours: Vec<u32> = Vec::new();
    for _ in 0..n {
        // The least degree, and the least among the last one's non-neighbours.
        let (mut best, mut best_deg) = (usize::MAX, usize::MAX);
        let (mut apart, mut apart_deg) = (usize::MAX, usize::MAX);
        for (v, set) in adj.iter().enumerate() {
            if done[v] {
                continue;
            }
            if set.len() < best_deg {
                (best, best_deg) = (v, set.len());
            }
            if interleave && set.len() < apart_deg && !last_neighbours.contains(&(v as u32)) {
                (apart, apart_deg) = (v, set.len());
            }
        }
        if interleave && apart_deg <= best_deg + 1 {
            best = apart;
        }
        done[best] = true;
        perm.push(best as u32);
        let nb: Vec<u32> = adj[best].iter().copied().collect();
        for &a in &nb {
            adj[a as usize].remove(&(best as u32));
            for &b in &nb {
                if a != b {
                    adj[a as usize].insert(b);
                }
            }
        }
        adj[best].clear();
        last_neighbours = nb;
    }
    perm
}

impl LdlPattern {
    /// Symbolic factorisation of a pattern of `nb` blocks already in elimination order (its
    /// edges between blocks), without a pad until `ordered_pattern` places one.
    pub(crate) fn new(nb: usize, edges: &[(u32, u32)]) -> LdlPattern {
        // Elimination in the given order: the later neighbours of j form column j of L,
        // and become a clique (fill).
        let mut adj: Vec<BTreeSet<u32>> = vec![BTreeSet::new(); nb];
        for &(a, b) in edges {
            if a != b {
                adj[a as usize].insert(b);
                adj[b as usize].insert(a);
            }
        }
        let mut cols: Vec<Vec<u32>> = Vec::with_capacity(nb);
        for j in 0..nb {
            let later: Vec<u32> = adj[j].iter().copied().filter(|&k| k as usize > j).collect();
            for &a in &later {
                for &b in &later {
                    if a != b {
                        adj[a as usize].insert(b);
                    }
                }
            }
            cols.push(later);
        }
        let mut col_ptr = Vec::with_capacity(nb + 1);
        let mut row_idx = Vec::new();
        col_ptr.push(0u32);
        for c in &cols {
            row_idx.extend_from_slice(c);
            col_ptr.push(row_idx.len() as u32);
        }
        // Row structure.
        let mut count = vec![0u32; nb + 1];
        for &r in &row_idx {
            count[r as usize + 1] += 1;
        }
        for i in 0..nb {
            count[i + 1] += count[i];
        }
        let row_ptr = count.clone();
        let mut fill = count;
        let mut rows = vec![RowEntry::default(); row_idx.len()];
        for k in 0..nb {
            for p in col_ptr[k]..col_ptr[k + 1] {
                let r = row_idx[p as usize] as usize;
                rows[fill[r] as usize] = RowEntry { p, k: k as u32, below_end: col_ptr[k + 1] };
                fill[r] += 1;
            }
        }
        let mut update_pos = Vec::new();
        for j in 0..nb {
            let column_j = &row_idx[col_ptr[j] as usize..col_ptr[j + 1] as usize];
            for e in &rows[row_ptr[j] as usize..row_ptr[j + 1] as usize] {
                for &r in &row_idx[e.p as usize + 1..e.below_end as usize] {
                    // Fill makes every later row of column k a row of column j.
                    let at = column_j.binary_search(&r).expect("symbolic fill");
                    update_pos.push(at as u32);
                }
            }
        }
        LdlPattern { nb, pad: u32::MAX, col_ptr, row_idx, row_ptr, rows, update_pos }
    }

    /// Length of a vector of the system's unknowns: the unknowns and the pad, if any.
    pub(crate) fn len(&self) -> usize {
        2 * self.nb
    }

    /// Number of unknowns of the system (the pad not counted).
    pub(crate) fn unknowns(&self) -> usize {
        2 * self.nb - usize::from(self.pad != u32::MAX)
    }

    /// Number of blocks of L below the diagonal.
    pub(crate) fn blocks(&self) -> usize {
        self.row_idx.len()
    }

    /// Number of values L keeps below the diagonal: four per block, one per diagonal block.
    pub(crate) fn nnz(&self) -> usize {
        BLOCK * self.blocks() + self.nb
    }

    /// Slot of entry (i, j); `u32::MAX` stands for an unknown that is not in the system.
    pub(crate) fn slot(&self, i: u32, j: u32) -> Slot {
        if i == u32::MAX || j == u32::MAX {
            return Slot::NONE;
        }
        let (r, c) = if i >= j { (i, j) } else { (j, i) };
        let within = 2 * (r % 2) + c % 2;
        let (rb, cb) = (r / 2, c / 2);
        if rb == cb {
            return Slot { at: (1 + BLOCK * (self.blocks() + rb as usize) + within as usize) as u32, twice: false };
        }
        let lo = self.col_ptr[cb as usize] as usize;
        let hi = self.col_ptr[cb as usize + 1] as usize;
        match self.row_idx[lo..hi].binary_search(&rb) {
            Ok(k) => Slot { at: (1 + BLOCK * (lo + k) + within as usize) as u32, twice: false },
            Err(_) => panic!("entry ({i},{j}) outside the symbolic pattern"),
        }
    }

    /// Slot for an off-diagonal pair (i, j) of a symmetric stamp; merged unknowns give
    /// their diagonal, added twice.
    pub(crate) fn pair_slot(&self, i: u32, j: u32) -> Slot {
        if i != u32::MAX && i == j {
            Slot { twice: true, ..self.slot(i, i) }
        } else {
            self.slot(i, j)
        }
    }
}

/// a · b for 2×2 blocks (row-major).
#[inline(always)]
fn mul(a: [f64; 4], b: [f64; 4]) -> [f64; 4] {
    [a[0] * b[0] + a[1] * b[2], a[0] * b[1] + a[1] * b[3], a[2] * b[0] + a[3] * b[2], a[2] * b[1] + a[3] * b[3]]
}

/// a · bᵀ for 2×2 blocks (row-major).
#[inline(always)]
fn mul_t(a: [f64; 4], b: [f64; 4]) -> [f64; 4] {
    [a[0] * b[0] + a[1] * b[1], a[0] * b[2] + a[1] * b[3], a[2] * b[0] + a[3] * b[1], a[2] * b[2] + a[3] * b[3]]
}

/// The block at `at` of `v`.
///
/// # Safety
/// `at + 4 <= v.len()`.
#[inline(always)]
unsafe fn load(v: &[f64], at: usize) -> [f64; 4] {
    // SAFETY: the caller's.
    unsafe { [*v.get_unchecked(at), *v.get_unchecked(at + 1), *v.get_unchecked(at + 2), *v.get_unchecked(at + 3)] }
}

impl LdlFactor {
    /// Zero values for `pattern`.
    pub(crate) fn new(pattern: &LdlPattern) -> LdlFactor {
        let lower = BLOCK * pattern.blocks();
        let mut base = vec![0.0; 1 + lower + BLOCK * pattern.nb];
        if pattern.pad != u32::MAX {
            base[pattern.slot(pattern.pad, pattern.pad).at as usize] = 1.0;
        }
        LdlFactor { entries: base.clone(), lower, d_inv: vec![[0.0; 3]; pattern.nb], base, negative: 0 }
    }

    /// Number of negative pivots (eigenvalues) of the matrix last factored.
    pub(crate) fn negative_pivots(&self) -> u32 {
        self.negative
    }

    /// Sets the values to the base before an assembly: zeros (the pad's diagonal 1), or
    /// what `keep_as_base` kept.
    pub(crate) fn clear(&mut self) {
        self.entries.copy_from_slice(&self.base);
    }

    /// Keeps the values stamped so far as the base every `clear` starts from: the stamps
    /// that are the same at every step.
    pub(crate) fn keep_as_base(&mut self) {
        self.base.copy_from_slice(&self.entries);
    }

    /// Adds `v` to the entry at `s` (the lower entry for an off-diagonal pair).
    #[inline]
    pub(crate) fn add(&mut self, s: Slot, v: f64) {
        self.entries[s.at as usize] += if s.twice { 2.0 * v } else { v };
    }

    /// Numeric factorisation in place (left-looking, by blocks). Returns false on a
    /// vanishing pivot. Block column j accumulates its updates in place, at the positions
    /// the pattern lists, from the columns before it.
    pub(crate) fn factor(&mut self, pattern: &LdlPattern) -> bool {
        self.check_sizes(pattern);
        let LdlPattern { nb, col_ptr, row_ptr, rows, update_pos, .. } = pattern;
        let (low, diag) = self.entries[1..].split_at_mut(self.lower);
        let mut negative = 0;
        let mut next = 0;
        for j in 0..*nb {
            let (start, end) = (BLOCK * col_ptr[j] as usize, BLOCK * col_ptr[j + 1] as usize);
            let dj = &diag[BLOCK * j..BLOCK * j + BLOCK];
            let (mut a, mut b, mut c) = (dj[0], dj[2], dj[3]);
            // Each pivot's scale: its entry and the largest update it took (as `f64::max`,
            // a NaN term passed over, without its branches).
            let (mut scale_a, mut scale_c) = (a.abs(), c.abs());
            for e in &rows[row_ptr[j] as usize..row_ptr[j + 1] as usize] {
                let (p, below) = (BLOCK * e.p as usize, (e.below_end - e.p - 1) as usize);
                // SAFETY: the pattern built every row entry, its column's blocks below it and
                // their update positions within its own sizes (`LdlPattern::new`), and
                // `check_sizes` holds these values to the same sizes: `p < below_end <=
                // blocks`, `k < nb`, `next + below <= update_pos.len()` and
                // `start + 4 at < end <= 4 blocks`. Column k < j is read, column j written:
                // distinct blocks.
                unsafe {
                    let l_jk = load(low, p);
                    let dk = load(diag, BLOCK * e.k as usize);
                    let dk = [dk[0], dk[2], dk[2], dk[3]];
                    let t = mul(l_jk, dk);
                    let u = mul_t(t, l_jk);
                    a -= u[0];
                    b -= u[2];
                    c -= u[3];
                    scale_a = if u[0].abs() > scale_a { u[0].abs() } else { scale_a };
                    scale_c = if u[3].abs() > scale_c { u[3].abs() } else { scale_c };
                    for q in 0..below {
                        let l = load(low, p + BLOCK * (1 + q));
                        let at = start + BLOCK * *update_pos.get_unchecked(next + q) as usize;
                        let d = mul_t(l, t);
                        for (m, dm) in d.iter().enumerate() {
                            *low.get_unchecked_mut(at + m) -= dm;
                        }
                    }
                }
                next += below;
            }
            // The block's two scalar pivots: a, then c − b²/a.
            if !(a.abs() > 1e-13 * scale_a) || !a.is_finite() {
                return false;
            }
            let l10 = b / a;
            let c1 = c - l10 * b;
            let scale_c = if (l10 * b).abs() > scale_c { (l10 * b).abs() } else { scale_c };
            if !(c1.abs() > 1e-13 * scale_c) || !c1.is_finite() {
                return false;
            }
            negative += (a < 0.0) as u32 + (c1 < 0.0) as u32;
            let dj = &mut diag[BLOCK * j..BLOCK * j + BLOCK];
            (dj[0], dj[2], dj[3]) = (a, b, c);
            // D⁻¹ = [c, −b; −b, a] / (a c1), det = a · c1.
            let inv_det = 1.0 / (a * c1);
            let (i00, i10, i11) = (c * inv_det, -b * inv_det, a * inv_det);
            self.d_inv[j] = [i00, i10, i11];
            for blk in low[start..end].chunks_exact_mut(BLOCK) {
                let (x0, x1, x2, x3) = (blk[0], blk[1], blk[2], blk[3]);
                blk[0] = x0 * i00 + x1 * i10;
                blk[1] = x0 * i10 + x1 * i11;
                blk[2] = x2 * i00 + x3 * i10;
                blk[3] = x2 * i10 + x3 * i11;
            }
        }
        self.negative = negative;
        true
    }

    /// The values are those of `pattern`: every index the pattern holds is within them.
    fn check_sizes(&self, pattern: &LdlPattern) {
        assert!(
            self.lower == BLOCK * pattern.blocks()
                && self.entries.len() == 1 + self.lower + BLOCK * pattern.nb
                && self.d_inv.len() == pattern.nb,
            "an LDLᵀ factor used with a pattern it was not made for"
        );
    }

    /// Solves L D Lᵀ x = b in place (b on input, x on output), after `factor`. `x` holds
    /// `pattern.len()` values (the pad's is left at 0).
    pub(crate) fn solve(&self, pattern: &LdlPattern, x: &mut [f64]) {
        self.check_sizes(pattern);
        let LdlPattern { nb, col_ptr, row_idx, .. } = pattern;
        let nb = *nb;
        assert!(x.len() >= 2 * nb, "a right-hand side shorter than the system");
        let low = &self.entries[1..1 + self.lower];
        for j in 0..nb {
            let (x0, x1) = (x[2 * j], x[2 * j + 1]);
            if x0 != 0.0 || x1 != 0.0 {
                for p in col_ptr[j] as usize..col_ptr[j + 1] as usize {
                    // SAFETY: `p < blocks` (the column pointers end there), and every block
                    // row of the pattern is below nb, so `2 r + 1 < 2 nb <= x.len()`.
                    unsafe {
                        let r = 2 * *row_idx.get_unchecked(p) as usize;
                        let l = load(low, BLOCK * p);
                        *x.get_unchecked_mut(r) -= l[0] * x0 + l[1] * x1;
                        *x.get_unchecked_mut(r + 1) -= l[2] * x0 + l[3] * x1;
                    }
                }
            }
        }
        for (xj, d) in x[..2 * nb].chunks_exact_mut(2).zip(&self.d_inv) {
            let (x0, x1) = (xj[0], xj[1]);
            xj[0] = d[0] * x0 + d[1] * x1;
            xj[1] = d[1] * x0 + d[2] * x1;
        }
        for j in (0..nb).rev() {
            let (mut s0, mut s1) = (x[2 * j], x[2 * j + 1]);
            for p in col_ptr[j] as usize..col_ptr[j + 1] as usize {
                // SAFETY: as in the forward sweep.
                unsafe {
                    let r = 2 * *row_idx.get_unchecked(p) as usize;
                    let l = load(low, BLOCK * p);
                    let (y0, y1) = (*x.get_unchecked(r), *x.get_unchecked(r + 1));
                    s0 -= l[0] * y0 + l[2] * y1;
                    s1 -= l[1] * y0 + l[3] * y1;
                }
            }
            x[2 * j] = s0;
            x[2 * j + 1] = s1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The longest chain of columns each of which waits on the one before in the
    /// elimination tree (a column's parent is its first row below the diagonal).
    fn critical_path(p: &LdlPattern) -> usize {
        let mut depth = vec![1usize; p.nb];
        for j in 0..p.nb {
            let (lo, hi) = (p.col_ptr[j] as usize, p.col_ptr[j + 1] as usize);
            if lo < hi {
                let parent = p.row_idx[lo] as usize;
                depth[parent] = depth[parent].max(depth[j] + 1);
            }
        }
        depth.into_iter().max().unwrap_or(0)
    }

    #[test]
    fn interleaved_minimum_degree_halves_a_ladders_critical_path_with_the_same_fill() {
        // A double track: two rails of 40 nodes, a rung at every node (cross-bonds).
        let rungs = 40u32;
        let mut edges = Vec::new();
        for i in 0..rungs {
            edges.push((i, rungs + i));
            if i + 1 < rungs {
                edges.push((i, i + 1));
                edges.push((rungs + i, rungs + i + 1));
            }
        }
        let n = 2 * rungs as usize;
        let (plain, _) = pattern_in_order(n, &edges, &minimum_degree(n, &edges, false));
        let (interleaved, _) = pattern_in_order(n, &edges, &minimum_degree(n, &edges, true));
        assert_eq!(interleaved.blocks(), plain.blocks());
        let (cp_plain, cp_interleaved) = (critical_path(&plain), critical_path(&interleaved));
        assert!(cp_plain >= n - 2, "plain minimum degree eliminates from one end: {cp_plain}");
        // From both ends at once: about half (79 columns against 41 here).
        assert!(2 * cp_interleaved <= cp_plain + 4, "{cp_interleaved} against {cp_plain}");
    }

    #[test]
    fn every_unknown_has_a_place_of_its_own_and_the_pairs_asked_for_share_a_block() {
        let mut seed = 12345u64;
        let mut next = |m: u64| (crate::test_random::next_state(&mut seed) >> 33) % m;
        for _ in 0..50 {
            let n = 5 + next(40) as usize;
            let edges: Vec<(u32, u32)> = (0..2 * n).map(|_| (next(n as u64) as u32, next(n as u64) as u32)).collect();
            let pairs: Vec<(u32, u32)> = (0..n / 3).map(|k| (3 * k as u32, 3 * k as u32 + 1)).collect();
            let (ordered, new_of) = ordered_pattern(n, &edges, &pairs);
            let mut seen = new_of.clone();
            seen.sort_unstable();
            seen.dedup();
            assert_eq!(seen.len(), n);
            assert_eq!(ordered.len(), n + n % 2);
            assert!(seen.iter().all(|&v| (v as usize) < ordered.len()));
            assert_eq!(ordered.pad == u32::MAX, n % 2 == 0);
            for &(a, b) in &pairs {
                assert_eq!(new_of[a as usize] / 2, new_of[b as usize] / 2, "pair ({a}, {b})");
            }
        }
    }

    /// Random symmetric systems (a Laplacian with a diagonal of either sign, some pairs of
    /// unknowns stamped as merged): the solve against dense elimination, and the negative
    /// pivots against the negative pivots of dense LDLᵀ (the matrix's negative eigenvalues).
    #[test]
    fn random_systems_solve_as_dense_elimination_with_the_same_inertia() {
        let mut seed = 777u64;
        let mut next = |m: u64| (crate::test_random::next_state(&mut seed) >> 33) % m;
        let mut indefinite = 0;
        for case in 0..200 {
            let n = 1 + next(24) as usize;
            let edges: Vec<(u32, u32)> = (0..2 * n).map(|_| (next(n as u64) as u32, next(n as u64) as u32)).collect();
            let pairs: Vec<(u32, u32)> = (0..n as u32 / 2).map(|k| (2 * k, 2 * k + 1)).collect();
            let (pattern, new_of) = ordered_pattern(n, &edges, &pairs);
            let mut ldl = LdlFactor::new(&pattern);
            let mut dense = vec![vec![0.0; n]; n];
            ldl.clear();
            for &(a, b) in &edges {
                let g = 1.0 + next(100) as f64 / 10.0;
                stamp_edge(&mut ldl, &pattern, &new_of, &mut dense, (a, b), g);
            }
            // Mostly positive; in every other case, some negative load terms of up to
            // several times a node's conductances.
            for (i, row) in dense.iter_mut().enumerate() {
                let d = if case % 2 == 0 && next(3) == 0 {
                    -(0.1 + next(100) as f64 / 4.0)
                } else {
                    0.5 + next(10) as f64 / 10.0
                };
                ldl.add(pattern.slot(new_of[i], new_of[i]), d);
                row[i] += d;
            }
            let Some(dense_negative) = dense_pivot_signs(&dense) else { continue };
            if !ldl.factor(&pattern) {
                // Another order may meet a vanishing pivot where the natural one does not.
                continue;
            }
            assert_eq!(ldl.negative_pivots(), dense_negative, "case {case}");
            indefinite += (dense_negative > 0) as u32;
            let b: Vec<f64> = (0..n).map(|i| (i as f64) - 2.0).collect();
            let mut x = vec![0.0; pattern.len()];
            for i in 0..n {
                x[new_of[i] as usize] = b[i];
            }
            ldl.solve(&pattern, &mut x);
            if pattern.pad != u32::MAX {
                assert_eq!(x[pattern.pad as usize], 0.0);
            }
            for i in 0..n {
                let s: f64 = (0..n).map(|j| dense[i][j] * x[new_of[j] as usize]).sum();
                let scale: f64 = 1.0 + (0..n).map(|j| (dense[i][j] * x[new_of[j] as usize]).abs()).sum::<f64>();
                assert!((s - b[i]).abs() < 1e-9 * scale, "case {case} row {i}: {s} vs {}", b[i]);
            }
        }
        assert!(indefinite >= 30, "only {indefinite} indefinite cases");
    }

    /// A conductance `g` between unknowns a and b, into the factor (numbered by `new_of`)
    /// and into the dense matrix (numbered as given).
    fn stamp_edge(
        ldl: &mut LdlFactor,
        p: &LdlPattern,
        new_of: &[u32],
        dense: &mut [Vec<f64>],
        (a, b): (u32, u32),
        g: f64,
    ) {
        let (na, nb) = (new_of[a as usize], new_of[b as usize]);
        ldl.add(p.slot(na, na), g);
        ldl.add(p.slot(nb, nb), g);
        ldl.add(p.pair_slot(na, nb), -g);
        let (a, b) = (a as usize, b as usize);
        dense[a][a] += g;
        dense[b][b] += g;
        dense[a][b] -= g;
        dense[b][a] -= g;
    }

    /// Negative pivots of dense LDLᵀ in the natural order (`None` where one vanishes).
    fn dense_pivot_signs(a: &[Vec<f64>]) -> Option<u32> {
        let n = a.len();
        let mut m = a.to_vec();
        let mut negative = 0;
        for k in 0..n {
            let d = m[k][k];
            if d.abs() < 1e-6 {
                return None;
            }
            negative += (d < 0.0) as u32;
            for i in k + 1..n {
                let f = m[i][k] / d;
                for j in k..n {
                    m[i][j] -= f * m[k][j];
                }
            }
        }
        Some(negative)
    }

    #[test]
    fn solves_a_small_spd_system_against_dense_elimination() {
        // Ring of 6 nodes plus a chord, grounded through the diagonal.
        let edges: Vec<(u32, u32)> = vec![(0, 1), (1, 2), (2, 3), (3, 4), (4, 5), (5, 0), (1, 4)];
        let n = 6;
        let (pattern, inv) = ordered_pattern(n, &edges, &[(0, 3)]);
        let mut ldl = LdlFactor::new(&pattern);
        let mut dense = vec![vec![0.0; n]; n];
        ldl.clear();
        for (e, &(a, b)) in edges.iter().enumerate() {
            stamp_edge(&mut ldl, &pattern, &inv, &mut dense, (a, b), 1.0 + e as f64);
        }
        for i in 0..n {
            ldl.add(pattern.slot(inv[i], inv[i]), 0.5);
            dense[i][i] += 0.5;
        }
        assert!(ldl.factor(&pattern));
        let b: Vec<f64> = (0..n).map(|i| (i as f64) - 2.0).collect();
        let mut x = vec![0.0; pattern.len()];
        for i in 0..n {
            x[inv[i] as usize] = b[i];
        }
        ldl.solve(&pattern, &mut x);
        // Residual check in the original numbering.
        for i in 0..n {
            let mut s = 0.0;
            for j in 0..n {
                s += dense[i][j] * x[inv[j] as usize];
            }
            assert!((s - b[i]).abs() < 1e-12, "row {i}: {s} vs {}", b[i]);
        }
    }
}
