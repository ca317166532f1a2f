//! Trailing windows over every step: a quantity's last values in one ring (as long as its
//! longest window), and per window the running sums of the values and of their squares.
//! A window of n steps is full once n steps have been seen; its mean is the sum over n.
//! The sums are recomputed once per n steps, so that adding and subtracting never
//! accumulates rounding (amortised O(1) per step): where the windows' lengths have a common
//! block of steps, from the sums of the blocks (each block summed once, from rows still in
//! the cache), else from the ring's rows. Sized once, no allocation per step.

/// `width` quantities stepped together (every substation's rectifier current, inverter
/// current and power; every conductor's current), with the windows of `lengths` steps.
/// One row of the ring per step, so that a step's update runs over contiguous memory.
#[derive(Debug, Clone)]
pub struct Trailing {
    width: usize,
    /// `cap` rows of `width` values.
    ring: Vec<f64>,
    cap: usize,
    /// The row the next step goes to.
    head: usize,
    /// Steps seen.
    seen: u64,
    /// `width` zeros: the row leaving a window that is not yet full.
    zeros: Vec<f64>,
    /// Steps per block (the lengths' greatest common divisor; 0: no blocks), and a ring of
    /// the last blocks' sums (`2 width` each: the sums, then the sums of squares), the next
    /// one to be written at `block_head`.
    block: usize,
    block_sums: Vec<f64>,
    block_head: usize,
    pub windows: Vec<WindowSums>,
    /// Over every step of the run.
    pub total: Vec<f64>,
    pub total_sq: Vec<f64>,
}

/// One window's running sums per quantity, and the highest sums of its full windows with
/// the time each was reached (the end of the window). The sums rank as the means and
/// rms do (one length per window): [`mean`](Self::mean) and [`rms`](Self::rms) convert.
#[derive(Debug, Clone)]
pub struct WindowSums {
    pub steps: usize,
    pub sum: Vec<f64>,
    pub sum_sq: Vec<f64>,
    pub max_sum: Vec<f64>,
    pub max_sum_at_s: Vec<f64>,
    pub max_sum_sq: Vec<f64>,
    pub max_sum_sq_at_s: Vec<f64>,
    /// Steps since the sums were last recomputed exactly.
    since_exact: usize,
}

impl WindowSums {
    /// The step's values `x` in, the leaving row's `old` out; with `offer_at_s`, the sums
    /// offered to their highest at that time, in the same pass.
    #[inline]
    fn add(&mut self, x: &[f64], old: &[f64], offer_at_s: Option<f64>) {
        let sums = self.sum.iter_mut().zip(&mut self.sum_sq).zip(x).zip(old);
        let Some(t_s) = offer_at_s else {
            for (((s, q), &v), &o) in sums {
                *s += v - o;
                *q += v * v - o * o;
            }
            return;
        };
        let highest = self.max_sum.iter_mut().zip(&mut self.max_sum_at_s);
        let highest_sq = self.max_sum_sq.iter_mut().zip(&mut self.max_sum_sq_at_s);
        for (((((s, q), &v), &o), (m, at)), (mq, atq)) in sums.zip(highest).zip(highest_sq) {
            *s += v - o;
            *q += v * v - o * o;
            offer(m, at, *s, t_s);
            offer(mq, atq, *q, t_s);
        }
    }

    /// Offers every sum to its highest at `t_s`.
    fn offer_sums(&mut self, t_s: f64) {
        for ((m, at), &s) in self.max_sum.iter_mut().zip(&mut self.max_sum_at_s).zip(&self.sum) {
            offer(m, at, s, t_s);
        }
        for ((m, at), &s) in self.max_sum_sq.iter_mut().zip(&mut self.max_sum_sq_at_s).zip(&self.sum_sq) {
            offer(m, at, s, t_s);
        }
    }

    /// Mean over the window of a sum of it.
    #[inline]
    pub fn mean(&self, sum: f64) -> f64 {
        sum / self.steps as f64
    }

    /// Root mean square over the window of a sum of squares of it.
    #[inline]
    pub fn rms(&self, sum_sq: f64) -> f64 {
        (sum_sq / self.steps as f64).max(0.0).sqrt()
    }
}

impl Trailing {
    /// `width` quantities, windows of `lengths` steps (each at least 1).
    pub fn new(width: usize, lengths: &[usize]) -> Trailing {
        let cap = lengths.iter().copied().max().unwrap_or(0).max(1);
        let zeros = vec![0.0; width];
        let window = |n: usize| WindowSums {
            steps: n.max(1),
            sum: zeros.clone(),
            sum_sq: zeros.clone(),
            max_sum: vec![f64::NEG_INFINITY; width],
            max_sum_at_s: zeros.clone(),
            max_sum_sq: vec![f64::NEG_INFINITY; width],
            max_sum_sq_at_s: zeros.clone(),
            since_exact: 0,
        };
        let block = lengths.iter().fold(0, |g, &n| gcd(g, n.max(1)));
        // Blocks pay where they are long enough to spare reading their rows again.
        let block = if block >= MIN_BLOCK_STEPS && cap > block { block } else { 0 };
        Trailing {
            width,
            ring: vec![0.0; cap * width],
            cap,
            head: 0,
            seen: 0,
            zeros: zeros.clone(),
            block,
            block_sums: vec![0.0; cap.checked_div(block).unwrap_or(0) * 2 * width],
            block_head: 0,
            windows: lengths.iter().map(|&n| window(n)).collect(),
            total: zeros.clone(),
            total_sq: zeros,
        }
    }

    /// Steps seen so far.
    pub fn seen(&self) -> u64 {
        self.seen
    }

    /// Whether window `k` is full (it has seen its length of steps).
    #[inline]
    pub fn full(&self, k: usize) -> bool {
        self.seen >= self.windows[k].steps as u64
    }

    /// The step ending at `t_s`, with values `x` (`width` of them).
    pub fn push(&mut self, x: &[f64], t_s: f64) {
        let w = self.width;
        debug_assert_eq!(x.len(), w);
        for ((tot, sq), &v) in self.total.iter_mut().zip(&mut self.total_sq).zip(x) {
            *tot += v;
            *sq += v * v;
        }
        let mut stale = false;
        for win in &mut self.windows {
            // The row leaving: win.steps steps back (the row about to be overwritten when
            // the window is the ring's length); zeros while the window fills.
            let old = if self.seen >= win.steps as u64 {
                let at = (self.head + self.cap - win.steps) % self.cap;
                &self.ring[at * w..at * w + w]
            } else {
                &self.zeros[..]
            };
            win.since_exact += 1;
            let exact_now = win.since_exact >= win.steps;
            stale |= exact_now;
            // A window full after this step offers its sums to its highest in the same pass,
            // unless they are recomputed first.
            let offer = self.seen + 1 >= win.steps as u64 && !exact_now;
            win.add(x, old, offer.then_some(t_s));
        }
        self.ring[self.head * w..self.head * w + w].copy_from_slice(x);
        self.head += 1;
        if self.head == self.cap {
            self.head = 0;
        }
        self.seen += 1;
        if self.block > 0 && self.seen % self.block as u64 == 0 {
            self.close_block();
        }
        if stale {
            for k in 0..self.windows.len() {
                if self.windows[k].since_exact >= self.windows[k].steps {
                    self.windows[k].since_exact = 0;
                    self.recompute(k);
                    if self.full(k) {
                        self.windows[k].offer_sums(t_s);
                    }
                }
            }
        }
    }

    /// The block just completed: the sums of its rows, oldest first, into the blocks' ring.
    fn close_block(&mut self) {
        let w = self.width;
        let at = self.block_head * 2 * w;
        let (older, newer) = last_rows(&self.ring, w, self.head, self.block);
        let (sum, sum_sq) = self.block_sums[at..at + 2 * w].split_at_mut(w);
        sum.fill(0.0);
        sum_sq.fill(0.0);
        add_rows(sum, sum_sq, older, newer);
        self.block_head = (self.block_head + 1) % (self.cap / self.block);
    }

    /// Window k's sums exactly: of the blocks it spans where there are blocks (its
    /// recomputations fall on their ends: every length is a whole number of blocks), else of
    /// its rows.
    fn recompute(&mut self, k: usize) {
        let w = self.width;
        let n = (self.windows[k].steps as u64).min(self.seen) as usize;
        let win = &mut self.windows[k];
        win.sum.fill(0.0);
        win.sum_sq.fill(0.0);
        if self.block > 0 && n % self.block == 0 {
            let (count, m) = (self.cap / self.block, n / self.block);
            for j in 0..m {
                let at = (self.block_head + count - m + j) % count * 2 * w;
                let (sums, squares) = self.block_sums[at..at + 2 * w].split_at(w);
                for ((s, q), (&v, &v2)) in win.sum.iter_mut().zip(&mut win.sum_sq).zip(sums.iter().zip(squares)) {
                    *s += v;
                    *q += v2;
                }
            }
            return;
        }
        let (older, newer) = last_rows(&self.ring, w, self.head, n);
        add_rows(&mut win.sum, &mut win.sum_sq, older, newer);
    }
}

/// Adds the rows of `older`, then of `newer` (each a whole number of rows as long as
/// `sum`), to the sums and the sums of squares.
fn add_rows(sum: &mut [f64], sum_sq: &mut [f64], older: &[f64], newer: &[f64]) {
    let w = sum.len();
    for row in older.chunks_exact(w).chain(newer.chunks_exact(w)) {
        for ((s, q), &v) in sum.iter_mut().zip(sum_sq.iter_mut()).zip(row) {
            *s += v;
            *q += v * v;
        }
    }
}

/// The last `n` rows (of `w` values) of a ring whose next row is `head`, oldest first, in
/// at most two runs.
fn last_rows(ring: &[f64], w: usize, head: usize, n: usize) -> (&[f64], &[f64]) {
    if n <= head {
        (&ring[(head - n) * w..head * w], &ring[..0])
    } else {
        (&ring[ring.len() - (n - head) * w..], &ring[..head * w])
    }
}

/// Fewest steps in a block worth its sums.
const MIN_BLOCK_STEPS: usize = 8;

/// Greatest common divisor (`gcd(0, n) = n`).
fn gcd(a: usize, b: usize) -> usize {
    if b == 0 {
        a
    } else {
        gcd(b, a % b)
    }
}

/// `s` as the highest `m`, reached at `t_s`, where it is higher (a NaN is never higher).
#[inline]
fn offer(m: &mut f64, at: &mut f64, s: f64, t_s: f64) {
    let higher = s > *m;
    *at = if higher { t_s } else { *at };
    *m = if higher { s } else { *m };
}

/// The highest value of a figure and the time it was reached.
#[derive(Debug, Clone, Copy)]
pub struct Highest {
    pub value: f64,
    pub at_s: f64,
}

impl Default for Highest {
    fn default() -> Highest {
        Highest { value: f64::NEG_INFINITY, at_s: 0.0 }
    }
}

impl Highest {
    #[inline]
    pub fn offer(&mut self, value: f64, at_s: f64) {
        if value > self.value {
            self.value = value;
            self.at_s = at_s;
        }
    }

    /// The value, `None` when nothing was offered.
    pub fn get(&self) -> Option<(f64, f64)> {
        self.value.is_finite().then_some((self.value, self.at_s))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The trailing mean and rms over the last n values, directly.
    fn direct(xs: &[f64], n: usize) -> (f64, f64) {
        let last = &xs[xs.len() - n..];
        let mean = last.iter().sum::<f64>() / n as f64;
        let rms = (last.iter().map(|x| x * x).sum::<f64>() / n as f64).sqrt();
        (mean, rms)
    }

    #[test]
    fn constant_gives_the_same_mean_and_rms_in_every_window() {
        let mut t = Trailing::new(2, &[1, 7, 60, 3600]);
        for k in 0..10_000 {
            t.push(&[412.5, -3.0], k as f64);
        }
        for w in &t.windows {
            for (c, x) in [412.5, -3.0f64].into_iter().enumerate() {
                assert!((w.mean(w.sum[c]) - x).abs() < 1e-9, "{}", w.mean(w.sum[c]));
                assert!((w.rms(w.sum_sq[c]) - x.abs()).abs() < 1e-9);
                assert!((w.mean(w.max_sum[c]) - x).abs() < 1e-9);
            }
        }
    }

    #[test]
    fn square_wave_rms_is_amplitude_times_root_duty() {
        // 1000 A for 15 steps, 0 for 45: duty 1/4, rms 1000 * sqrt(1/4) = 500 A, mean 250 A,
        // in any window of whole periods.
        let mut t = Trailing::new(1, &[60, 600]);
        for k in 0..6000 {
            t.push(&[if k % 60 < 15 { 1000.0 } else { 0.0 }], k as f64);
        }
        for w in &t.windows {
            assert!((w.rms(w.sum_sq[0]) - 500.0).abs() < 1e-9, "{}", w.rms(w.sum_sq[0]));
            assert!((w.mean(w.sum[0]) - 250.0).abs() < 1e-9);
        }
        // The 600-step window always holds whole periods: its highest rms is 500 A too.
        assert!((t.windows[1].rms(t.windows[1].max_sum_sq[0]) - 500.0).abs() < 1e-9);
    }

    #[test]
    fn windows_match_a_direct_sum_at_every_step() {
        let xs: Vec<f64> = (0..5000).map(|k| ((k * 7919) % 1013) as f64 * 1.37 - 300.0).collect();
        let lengths = [1, 3, 100, 999];
        let mut t = Trailing::new(1, &lengths);
        let mut highest = [f64::NEG_INFINITY; 4];
        for (k, &x) in xs.iter().enumerate() {
            t.push(&[x], k as f64);
            for (j, &n) in lengths.iter().enumerate() {
                assert_eq!(t.full(j), k + 1 >= n);
                if t.full(j) {
                    let w = &t.windows[j];
                    let (mean, rms) = direct(&xs[..=k], n);
                    highest[j] = highest[j].max(mean);
                    assert!((w.mean(w.sum[0]) - mean).abs() < 1e-9 * (1.0 + mean.abs()));
                    assert!((w.rms(w.sum_sq[0]) - rms).abs() < 1e-9 * (1.0 + rms));
                }
            }
        }
        for (j, w) in t.windows.iter().enumerate() {
            assert!((w.mean(w.max_sum[0]) - highest[j]).abs() < 1e-9 * (1.0 + highest[j].abs()));
        }
    }

    #[test]
    fn windows_recomputed_from_blocks_match_a_direct_sum_at_every_step() {
        // Lengths with a common block of 20 steps: the sums are recomputed from the blocks'.
        let xs: Vec<f64> = (0..7000).map(|k| ((k * 7919) % 1013) as f64 * 1.37 - 300.0).collect();
        let lengths = [20, 60, 1000, 2400];
        let mut t = Trailing::new(1, &lengths);
        assert_eq!(t.block, 20);
        for (k, &x) in xs.iter().enumerate() {
            t.push(&[x], k as f64);
            for (j, &n) in lengths.iter().enumerate() {
                if t.full(j) {
                    let w = &t.windows[j];
                    let (mean, rms) = direct(&xs[..=k], n);
                    assert!((w.mean(w.sum[0]) - mean).abs() < 1e-9 * (1.0 + mean.abs()), "step {k}, {n} steps");
                    assert!((w.rms(w.sum_sq[0]) - rms).abs() < 1e-9 * (1.0 + rms));
                }
            }
        }
    }

    #[test]
    fn a_window_longer_than_the_steps_is_never_full() {
        let mut t = Trailing::new(1, &[10, 100]);
        for k in 0..50 {
            t.push(&[1.0], k as f64);
        }
        assert!(t.full(0));
        assert!(!t.full(1));
        assert_eq!(t.windows[1].max_sum[0], f64::NEG_INFINITY);
        assert_eq!(t.total[0], 50.0);
    }
}
