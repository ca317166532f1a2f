//! Sparse symmetric LDLᵀ factorisation with a symbolic structure computed once.
//!
//! The fixed part of the supply network (conductor ends, link ends, substation points) keeps
//! its sparsity pattern for the whole run, so the ordering (minimum degree) and the pattern of
//! L are computed when the network is built; each Newton iteration only refills the values
//! and refactors in O(flops of the pattern). No pivoting: the matrices are nodal Jacobians
//! (a Laplacian plus diagonal-like load terms) whose pivots stay away from zero on the
//! physically meaningful branch; a vanishing pivot is reported, never divided by.
//!
//! The two halves are two types: [`LdlPattern`] (ordering-independent structure of L, built
//! once with the network, immutable) and [`LdlFactor`] (the values, refilled and factored by
//! the solver every Newton iteration).

use std::collections::BTreeSet;

/// Where a matrix entry lives in the factor's storage: a position of its entries (first a
/// sink for the entries that involve a grounded or inactive unknown, then the strictly
/// lower values, then the diagonal), and whether the value is added twice (an off-diagonal
/// pair whose two unknowns are one, merged). A stamp is one addition, without a branch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Slot {
    at: u32,
    twice: bool,
}

impl Slot {
    /// An entry that is dropped (its value goes to the sink, which nothing reads).
    pub(crate) const NONE: Slot = Slot { at: 0, twice: false };
}

/// The symbolic factorisation: the pattern of L for unknowns numbered in elimination order.
#[derive(Debug, Clone, Default)]
pub(crate) struct LdlPattern {
    n: usize,
    /// Column structure of L: rows `row_idx[col_ptr[j]..col_ptr[j+1]]` of column j, sorted.
    col_ptr: Vec<u32>,
    row_idx: Vec<u32>,
    /// Row structure of L: for row j, its entries `rows[row_ptr[j]..row_ptr[j+1]]`, in
    /// the order `LdlFactor::factor` updates column j from them.
    row_ptr: Vec<u32>,
    rows: Vec<RowEntry>,
    /// Where each update of the factorisation lands, in the order `LdlFactor::factor`
    /// makes them: for row j's entry L[j,k] at p, the entries of column k below it,
    /// `p + 1..col_ptr[k + 1]`, each subtract from this position of column j (counted from
    /// the column's first entry). Computed once, so the numeric factorisation needs no
    /// dense scratch column to scatter into.
    update_pos: Vec<u32>,
}

/// One entry L[j,k] of row j: where it is, its column, and the entries of column k below
/// it (`p + 1..below_end`), which update column j. One record, so the factorisation reads
/// one array per entry instead of four.
#[derive(Debug, Clone, Copy, Default)]
struct RowEntry {
    p: u32,
    k: u32,
    below_end: u32,
}

/// The numeric half: a matrix with the pattern's structure, assembled, then factored in place.
#[derive(Debug, Clone, Default)]
pub(crate) struct LdlFactor {
    /// The sink, the strictly lower values and the diagonal (see [`Slot`]): A's on input,
    /// L's and D's after `factor`.
    entries: Vec<f64>,
    /// Number of strictly lower values.
    nnz: usize,
    /// Negative pivots of the last successful `factor`: the matrix's negative eigenvalues
    /// (Sylvester's law of inertia), 0 when it is positive definite.
    negative: u32,
}

/// The symbolic factor of a graph's matrix (its edges; no `NONE`) in its elimination
/// order, with each unknown's new number (old -> new): minimum degree, interleaved where
/// that fills the factor no more than plain minimum degree does (on the benchmarks' lines
/// it fills exactly as much; see `minimum_degree`).
pub(crate) fn ordered_pattern(n: usize, edges: &[(u32, u32)]) -> (LdlPattern, Vec<u32>) {
    let plain = pattern_in_order(n, edges, &minimum_degree(n, edges, false));
    let interleaved = pattern_in_order(n, edges, &minimum_degree(n, edges, true));
    if interleaved.0.nnz() <= plain.0.nnz() {
        interleaved
    } else {
        plain
    }
}

/// The symbolic factor of a graph's matrix eliminated in the order `perm` (new -> old),
/// with each unknown's new number (old -> new).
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
    /// Symbolic factorisation of a pattern whose unknowns are already in elimination order.
    pub(crate) fn new(n: usize, edges: &[(u32, u32)]) -> LdlPattern {
        // Elimination in the given order: the later neighbours of j form column j of L,
        // and become a clique (fill).
        let mut adj: Vec<BTreeSet<u32>> = vec![BTreeSet::new(); n];
        for &(a, b) in edges {
            if a != b {
                adj[a as usize].insert(b);
                adj[b as usize].insert(a);
            }
        }
        let mut cols: Vec<Vec<u32>> = Vec::with_capacity(n);
        for j in 0..n {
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
        let mut col_ptr = Vec::with_capacity(n + 1);
        let mut row_idx = Vec::new();
        col_ptr.push(0u32);
        for c in &cols {
            row_idx.extend_from_slice(c);
            col_ptr.push(row_idx.len() as u32);
        }
        // Row structure.
        let mut count = vec![0u32; n + 1];
        for &r in &row_idx {
            count[r as usize + 1] += 1;
        }
        for i in 0..n {
            count[i + 1] += count[i];
        }
        let row_ptr = count.clone();
        let mut fill = count;
        let mut rows = vec![RowEntry::default(); row_idx.len()];
        for k in 0..n {
            for p in col_ptr[k]..col_ptr[k + 1] {
                let r = row_idx[p as usize] as usize;
                rows[fill[r] as usize] = RowEntry { p, k: k as u32, below_end: col_ptr[k + 1] };
                fill[r] += 1;
            }
        }
        let mut update_pos = Vec::new();
        for j in 0..n {
            let column_j = &row_idx[col_ptr[j] as usize..col_ptr[j + 1] as usize];
            for e in &rows[row_ptr[j] as usize..row_ptr[j + 1] as usize] {
                for &r in &row_idx[e.p as usize + 1..e.below_end as usize] {
                    // Fill makes every later row of column k a row of column j.
                    let at = column_j.binary_search(&r).expect("symbolic fill");
                    update_pos.push(at as u32);
                }
            }
        }
        LdlPattern { n, col_ptr, row_idx, row_ptr, rows, update_pos }
    }

    /// Number of unknowns.
    pub(crate) fn len(&self) -> usize {
        self.n
    }

    /// Number of strictly lower entries of L.
    pub(crate) fn nnz(&self) -> usize {
        self.row_idx.len()
    }

    /// Slot of entry (i, j); `u32::MAX` stands for an unknown that is not in the system.
    pub(crate) fn slot(&self, i: u32, j: u32) -> Slot {
        if i == u32::MAX || j == u32::MAX {
            return Slot::NONE;
        }
        if i == j {
            return Slot { at: (1 + self.nnz()) as u32 + i, twice: false };
        }
        let (r, c) = if i > j { (i, j) } else { (j, i) };
        let lo = self.col_ptr[c as usize] as usize;
        let hi = self.col_ptr[c as usize + 1] as usize;
        match self.row_idx[lo..hi].binary_search(&r) {
            Ok(k) => Slot { at: (1 + lo + k) as u32, twice: false },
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

impl LdlFactor {
    /// Zero values for `pattern`.
    pub(crate) fn new(pattern: &LdlPattern) -> LdlFactor {
        LdlFactor { entries: vec![0.0; 1 + pattern.nnz() + pattern.n], nnz: pattern.nnz(), negative: 0 }
    }

    /// Number of negative pivots (eigenvalues) of the matrix last factored.
    pub(crate) fn negative_pivots(&self) -> u32 {
        self.negative
    }

    /// Clears values before assembly.
    pub(crate) fn clear(&mut self) {
        self.entries.fill(0.0);
    }

    /// Adds `v` to the entry at `s` (the lower entry for an off-diagonal pair).
    #[inline]
    pub(crate) fn add(&mut self, s: Slot, v: f64) {
        self.entries[s.at as usize] += if s.twice { 2.0 * v } else { v };
    }

    /// The strictly lower values and the diagonal.
    fn values(&self) -> (&[f64], &[f64]) {
        self.entries[1..].split_at(self.nnz)
    }

    /// Numeric factorisation in place (left-looking). Returns false on a vanishing pivot.
    /// Column j accumulates its updates in place, at the positions the pattern lists, from
    /// the columns before it.
    pub(crate) fn factor(&mut self, pattern: &LdlPattern) -> bool {
        self.check_sizes(pattern);
        let LdlPattern { n, col_ptr, row_ptr, rows, update_pos, .. } = pattern;
        let (val, diag) = self.entries[1..].split_at_mut(self.nnz);
        let mut negative = 0;
        let mut next = 0;
        for j in 0..*n {
            let (start, end) = (col_ptr[j] as usize, col_ptr[j + 1] as usize);
            let mut d = diag[j];
            let mut scale = d.abs();
            for e in &rows[row_ptr[j] as usize..row_ptr[j + 1] as usize] {
                let (p, below) = (e.p as usize, (e.below_end - e.p - 1) as usize);
                // SAFETY: the pattern built every row entry, its column's entries below it
                // and their update positions within its own sizes (`LdlPattern::new`), and
                // `check_sizes` holds these values to the same sizes: `p < below_end <= nnz`,
                // `k < n`, `next + below <= update_pos.len()` and `start + at < end <= nnz`.
                // Column k < j is read, column j written: distinct entries.
                unsafe {
                    let l_jk = *val.get_unchecked(p);
                    let t = l_jk * *diag.get_unchecked(e.k as usize);
                    d -= l_jk * t;
                    // As `f64::max` (a NaN term is passed over), without its branches.
                    let a = (l_jk * t).abs();
                    scale = if a > scale { a } else { scale };
                    for u in 0..below {
                        let l = *val.get_unchecked(p + 1 + u);
                        let at = start + *update_pos.get_unchecked(next + u) as usize;
                        *val.get_unchecked_mut(at) -= l * t;
                    }
                }
                next += below;
            }
            if !(d.abs() > 1e-13 * scale) || !d.is_finite() {
                return false;
            }
            diag[j] = d;
            negative += (d < 0.0) as u32;
            let inv = 1.0 / d;
            for v in val[start..end].iter_mut() {
                *v *= inv;
            }
        }
        self.negative = negative;
        true
    }

    /// The values are those of `pattern`: every index the pattern holds is within them.
    fn check_sizes(&self, pattern: &LdlPattern) {
        assert!(
            self.nnz == pattern.nnz() && self.entries.len() == 1 + pattern.nnz() + pattern.n,
            "an LDLᵀ factor used with a pattern it was not made for"
        );
    }

    /// Solves L D Lᵀ x = b in place (b on input, x on output), after `factor`.
    pub(crate) fn solve(&self, pattern: &LdlPattern, x: &mut [f64]) {
        self.check_sizes(pattern);
        let LdlPattern { n, col_ptr, row_idx, .. } = pattern;
        let n = *n;
        assert!(x.len() >= n, "a right-hand side shorter than the system");
        let (val, diag) = self.values();
        for j in 0..n {
            let xj = x[j];
            if xj != 0.0 {
                for p in col_ptr[j] as usize..col_ptr[j + 1] as usize {
                    // SAFETY: `p < nnz` (the column pointers end at nnz), and every row index
                    // of the pattern is below n <= x.len().
                    unsafe {
                        let r = *row_idx.get_unchecked(p) as usize;
                        *x.get_unchecked_mut(r) -= *val.get_unchecked(p) * xj;
                    }
                }
            }
        }
        for (xj, d) in x[..n].iter_mut().zip(diag) {
            *xj /= d;
        }
        for j in (0..n).rev() {
            let mut s = x[j];
            for p in col_ptr[j] as usize..col_ptr[j + 1] as usize {
                // SAFETY: as in the forward sweep.
                unsafe {
                    s -= *val.get_unchecked(p) * *x.get_unchecked(*row_idx.get_unchecked(p) as usize);
                }
            }
            x[j] = s;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The longest chain of columns each of which waits on the one before in the
    /// elimination tree (a column's parent is its first row below the diagonal).
    fn critical_path(p: &LdlPattern) -> usize {
        let mut depth = vec![1usize; p.n];
        for j in 0..p.n {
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
        assert_eq!(interleaved.nnz(), plain.nnz());
        let (cp_plain, cp_interleaved) = (critical_path(&plain), critical_path(&interleaved));
        assert!(cp_plain >= n - 2, "plain minimum degree eliminates from one end: {cp_plain}");
        // From both ends at once: about half (79 columns against 41 here).
        assert!(2 * cp_interleaved <= cp_plain + 4, "{cp_interleaved} against {cp_plain}");
    }

    #[test]
    fn the_elimination_order_is_a_permutation_filling_no_more_than_minimum_degree() {
        let mut seed = 12345u64;
        let mut next = |m: u64| (crate::test_random::next_state(&mut seed) >> 33) % m;
        for _ in 0..50 {
            let n = 5 + next(40) as usize;
            let edges: Vec<(u32, u32)> = (0..2 * n).map(|_| (next(n as u64) as u32, next(n as u64) as u32)).collect();
            let (ordered, new_of) = ordered_pattern(n, &edges);
            let mut seen = new_of.clone();
            seen.sort_unstable();
            assert_eq!(seen, (0..n as u32).collect::<Vec<_>>());
            let (plain, _) = pattern_in_order(n, &edges, &minimum_degree(n, &edges, false));
            assert!(ordered.nnz() <= plain.nnz());
        }
    }

    #[test]
    fn solves_a_small_spd_system_against_dense_elimination() {
        // Ring of 6 nodes plus a chord, grounded through the diagonal.
        let edges: Vec<(u32, u32)> = vec![(0, 1), (1, 2), (2, 3), (3, 4), (4, 5), (5, 0), (1, 4)];
        let n = 6;
        let (pattern, inv) = ordered_pattern(n, &edges);
        let mut ldl = LdlFactor::new(&pattern);
        let mut dense = vec![vec![0.0; n]; n];
        ldl.clear();
        for (e, &(a, b)) in edges.iter().enumerate() {
            let g = 1.0 + e as f64;
            let (na, nb) = (inv[a as usize], inv[b as usize]);
            ldl.add(pattern.slot(na, na), g);
            ldl.add(pattern.slot(nb, nb), g);
            ldl.add(pattern.pair_slot(na, nb), -g);
            dense[a as usize][a as usize] += g;
            dense[b as usize][b as usize] += g;
            dense[a as usize][b as usize] -= g;
            dense[b as usize][a as usize] -= g;
        }
        for i in 0..n {
            ldl.add(pattern.slot(inv[i], inv[i]), 0.5);
            dense[i][i] += 0.5;
        }
        assert!(ldl.factor(&pattern));
        let b: Vec<f64> = (0..n).map(|i| (i as f64) - 2.0).collect();
        let mut x = vec![0.0; n];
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
