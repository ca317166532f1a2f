//! A uniform leaky return: series resistance `r` (Ω/m) and conductance to earth `g` (S/m)
//! along a stretch of length `L` between two nodes, with earth at potential 0.
//!
//! The potential obeys v'' = γ² v with γ = √(r g): between nodes at potentials v₀ and v₁,
//! v(x) = (v₀ sinh γ(L − x) + v₁ sinh γx) / sinh γL. Seen from its two ends the stretch is
//! exactly a π: a series conductance θ / (R sinh θ) and a shunt to earth at each end of
//! (G/2) · tanh(θ/2) / (θ/2), with R = rL, G = gL and θ = γL. So no node is added for the
//! leakage: the network's nodes and the solver's cost per step stay as they are. Where
//! r = 0 (an ideal return) the shunt is G/2 at each end, lumped.
//!
//! Only the integrals of the recorded quantities (leakage loss, current leaving the rails)
//! need series where θ is small; the π's forms have no cancellation at any θ.

/// Below this θ the loss integral's coefficients are taken from their series (the closed
/// forms cancel there); the first neglected term is below 1e-15 relative.
const SERIES_THETA: f64 = 0.1;

/// θ = γL of a stretch.
#[inline]
pub(crate) fn theta(r_per_m: f64, g_per_m: f64, len_m: f64) -> f64 {
    (r_per_m * g_per_m).sqrt() * len_m
}

/// The series conductance of the π (S) of a stretch with r > 0. With g = 0 it is 1/(rL),
/// computed as before leakage existed, so that a network without leakage gives the same
/// numbers to the last bit.
#[inline]
pub(crate) fn series_s(r_per_m: f64, g_per_m: f64, len_m: f64) -> f64 {
    if g_per_m == 0.0 {
        return 1.0 / (r_per_m * len_m);
    }
    let t = theta(r_per_m, g_per_m, len_m);
    // θ / sinh θ, without overflow for long stretches.
    let t_over_sinh = if t < 20.0 { t / t.sinh() } else { 2.0 * t * (-t).exp() / (1.0 - (-2.0 * t).exp()) };
    t_over_sinh / (r_per_m * len_m)
}

/// The shunt of the π to earth at each end (S). Lumped (G/2) where r = 0.
#[inline]
pub(crate) fn shunt_s(r_per_m: f64, g_per_m: f64, len_m: f64) -> f64 {
    if g_per_m == 0.0 {
        return 0.0;
    }
    let half_g = 0.5 * g_per_m * len_m;
    let h = 0.5 * theta(r_per_m, g_per_m, len_m);
    if h == 0.0 {
        half_g
    } else {
        half_g * h.tanh() / h
    }
}

/// A stretch's θ = γL and, where 0 < θ < 20, e^θ − 1: its π, its leakage integrals and its
/// profile take every hyperbolic function from these, so that one stretch needs one
/// `exp_m1` per step (a span without vehicles none).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct Theta {
    t: f64,
    /// e^θ − 1; 0 outside 0 < θ < 20, where it is not used.
    em: f64,
}

impl Theta {
    /// The θ of a stretch of `len_m` of a return with `r_per_m` and `g_per_m`.
    #[inline]
    pub(crate) fn of(r_per_m: f64, g_per_m: f64, len_m: f64) -> Theta {
        if g_per_m == 0.0 {
            // No leakage: θ = 0 without its square root.
            return Theta::default();
        }
        Theta::of_gamma(gamma(r_per_m, g_per_m), len_m)
    }

    /// The same from the return's γ = √(r g) (`gamma_per_m`, as [`gamma`]: the same θ to
    /// the bit), without its square root per stretch.
    #[inline]
    pub(crate) fn of_gamma(gamma_per_m: f64, len_m: f64) -> Theta {
        if gamma_per_m == 0.0 {
            return Theta::default();
        }
        let t = gamma_per_m * len_m;
        Theta { t, em: if t > 0.0 && t < 20.0 { t.exp_m1() } else { 0.0 } }
    }

    /// Its hyperbolic functions where 0 < θ < 20.
    #[inline]
    fn hyperbolic(self) -> Option<Hyperbolic> {
        (self.t > 0.0 && self.t < 20.0).then(|| Hyperbolic::of_exp_m1(self.em))
    }
}

/// The π of a stretch whose θ is `th`: ([`series_s`], [`shunt_s`]), their hyperbolic
/// functions from its e^θ − 1 where 0 < θ < 20 (the same numbers as those two to rounding;
/// without leakage exactly theirs).
#[inline]
pub(crate) fn pi_s(r_per_m: f64, g_per_m: f64, len_m: f64, th: Theta) -> (f64, f64) {
    let Some(h) = th.hyperbolic().filter(|_| g_per_m != 0.0) else {
        return (series_s(r_per_m, g_per_m, len_m), shunt_s(r_per_m, g_per_m, len_m));
    };
    let t = th.t;
    (t / h.sinh / (r_per_m * len_m), g_per_m * len_m * h.tanh_half / t)
}

/// sinh(a) / sinh(b) for 0 <= a <= b, b > 0, without overflow.
#[inline]
fn sinh_ratio(a: f64, b: f64) -> f64 {
    if b < 20.0 {
        a.sinh() / b.sinh()
    } else {
        (a - b).exp() * (1.0 - (-2.0 * a).exp()) / (1.0 - (-2.0 * b).exp())
    }
}

/// The potential at `x` (0..L from the first node) of a stretch whose nodes are at `v0` and
/// `v1` (V); linear where there is no leakage or no resistance (then constant: v0 = v1).
#[inline]
pub(crate) fn potential(v0: f64, v1: f64, r_per_m: f64, g_per_m: f64, len_m: f64, x: f64) -> f64 {
    let t = theta(r_per_m, g_per_m, len_m);
    if t == 0.0 || len_m <= 0.0 {
        let f = if len_m > 0.0 { x / len_m } else { 0.0 };
        return v0 + f * (v1 - v0);
    }
    let f = (x / len_m).clamp(0.0, 1.0);
    v0 * sinh_ratio((1.0 - f) * t, t) + v1 * sinh_ratio(f * t, t)
}

/// Below this θ the positive part of a profile crossing zero is integrated by one square
/// root (`positive_mean`): its rounding is that of tanh φ times at most cosh²θ (2.4 at 1).
const ALGEBRAIC_THETA: f64 = 1.0;

/// Below this θ (and from 20 on) a stretch's profile is taken point by point
/// ([`potential`]); between them as α e^u + β e^−u, whose terms cancel little there.
const EXP_FORM_THETA: std::ops::Range<f64> = 1e-3..20.0;

/// γ = √(r g) of a return (1/m).
#[inline]
pub(crate) fn gamma(r_per_m: f64, g_per_m: f64) -> f64 {
    (r_per_m * g_per_m).sqrt()
}

/// The return's potential along one stretch between two nodes of a solved network: from
/// `x0_m` at `v0` to `x1_m` at `v1` (m from the conductor's start, V).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct RailStretch {
    pub x0_m: f64,
    pub x1_m: f64,
    pub v0: f64,
    pub v1: f64,
    r_per_m: f64,
    g_per_m: f64,
    /// γ (1/m) where the profile is α e^u + β e^−u with u = γ(x − x0); 0 where it is
    /// taken point by point.
    gamma: f64,
    alpha: f64,
    beta: f64,
    /// e^θ.
    exp_theta: f64,
    /// β/α: e^{2γ(x − x0)} at its one extremum (where it is positive).
    turn: f64,
    /// What covers the rounding of its evaluations (V): its terms are at most about
    /// |v₀| + |v₁| over θ, at θ >= 1e-3.
    margin: f64,
}

impl RailStretch {
    /// The stretch of a return with `r_per_m` and `g_per_m` between its two nodes.
    #[cfg(test)]
    pub(crate) fn new(start: (f64, f64), end: (f64, f64), r_per_m: f64, g_per_m: f64) -> RailStretch {
        RailStretch::with_theta(start, end, r_per_m, g_per_m, Theta::of(r_per_m, g_per_m, end.0 - start.0))
    }

    /// The same, given its θ (`th`, of its length `x1_m − x0_m`).
    pub(crate) fn with_theta(
        (x0_m, v0): (f64, f64),
        (x1_m, v1): (f64, f64),
        r_per_m: f64,
        g_per_m: f64,
        th: Theta,
    ) -> RailStretch {
        let margin = 1e-11 * (v0.abs() + v1.abs());
        let mut s = RailStretch { x0_m, x1_m, v0, v1, r_per_m, g_per_m, margin, ..Default::default() };
        if EXP_FORM_THETA.contains(&th.t) {
            // e^θ and 1/(2 sinh θ) from one e^θ − 1, without cancellation at small θ.
            let (gamma, em) = (gamma(r_per_m, g_per_m), th.em);
            let et = 1.0 + em;
            let half_sh = et / (em * (em + 2.0));
            (s.gamma, s.exp_theta) = (gamma, et);
            (s.alpha, s.beta) = ((v1 - v0 / et) * half_sh, (v0 * et - v1) * half_sh);
            s.turn = s.beta / s.alpha;
        }
        s
    }

    /// γ (1/m) where the profile is α e^{γ(x − x0)} + β e^{−γ(x − x0)}; 0 where it is
    /// taken point by point.
    #[inline]
    pub fn gamma_per_m(&self) -> f64 {
        self.gamma
    }

    /// e^θ of a stretch with γ > 0: e^{γ(x − x0)} at its end.
    #[inline]
    pub(crate) fn exp_theta(&self) -> f64 {
        self.exp_theta
    }

    /// The potential where e^{γ(x − x0)} = `e` (V), for a stretch with γ > 0.
    #[inline]
    pub(crate) fn at_exp(&self, e: f64) -> f64 {
        self.alpha * e + self.beta / e
    }

    /// The same with 1/e given: `e_inv`.
    #[inline]
    pub(crate) fn at_exps(&self, e: f64, e_inv: f64) -> f64 {
        self.alpha * e + self.beta * e_inv
    }

    /// The profile about the place x_e where e^{γ(x − x0)} = `e` (and 1/e = `e_inv`), for a
    /// stretch with γ > 0: (A, B) with v = A·e^{γ(x − x_e)} + B·e^{−γ(x − x_e)}.
    #[inline]
    pub(crate) fn coefficients(&self, e: f64, e_inv: f64) -> (f64, f64) {
        (self.alpha * e, self.beta * e_inv)
    }

    /// The potential at `x_m` (clamped to the stretch, V).
    pub fn potential_v(&self, x_m: f64) -> f64 {
        let x = x_m.clamp(self.x0_m, self.x1_m);
        if self.gamma > 0.0 {
            return self.at_exp((self.gamma * (x - self.x0_m)).exp());
        }
        potential(self.v0, self.v1, self.r_per_m, self.g_per_m, self.x1_m - self.x0_m, x - self.x0_m)
    }

    /// The lowest and highest potential (V) over `xa_m..xb_m` (within the stretch), each
    /// widened by far more than the rounding of [`potential_v`](Self::potential_v).
    pub fn range_v(&self, xa_m: f64, xb_m: f64) -> (f64, f64) {
        if self.gamma > 0.0 {
            let e = |x: f64| (self.gamma * (x - self.x0_m)).exp();
            let (ea, eb) = (e(xa_m), e(xb_m));
            return self.range_between((ea, self.at_exp(ea)), (eb, self.at_exp(eb)));
        }
        let (lo, hi) = if self.r_per_m * self.g_per_m == 0.0 {
            // Linear (or constant).
            let (va, vb) = (self.potential_v(xa_m), self.potential_v(xb_m));
            (va.min(vb), va.max(vb))
        } else {
            // Convex where positive, concave where negative: never beyond its nodes and 0.
            (self.v0.min(self.v1).min(0.0), self.v0.max(self.v1).max(0.0))
        };
        (lo - self.margin, hi + self.margin)
    }

    /// The lowest and highest potential (V) over the whole stretch, widened as
    /// [`range_v`](Self::range_v).
    pub fn whole_range_v(&self) -> (f64, f64) {
        if self.gamma > 0.0 {
            return self.range_between((1.0, self.v0), (self.exp_theta, self.v1));
        }
        self.range_v(self.x0_m, self.x1_m)
    }

    /// The lowest and highest potential (V) between two places of a stretch with γ > 0,
    /// each given as (e^{γ(x − x0)}, its potential), widened as [`range_v`](Self::range_v).
    #[inline]
    pub(crate) fn range_between(&self, (ea, va): (f64, f64), (eb, vb): (f64, f64)) -> (f64, f64) {
        let (mut lo, mut hi) = if va < vb { (va, vb) } else { (vb, va) };
        // One extremum at most, where e^{2γ(x − x0)} = β/α.
        if self.turn > ea * ea && self.turn < eb * eb {
            let v = 2.0 * self.alpha.signum() * (self.alpha * self.beta).sqrt();
            (lo, hi) = (if v < lo { v } else { lo }, if v > hi { v } else { hi });
        }
        (lo - self.margin, hi + self.margin)
    }
}

/// Bounds of a stretch's profile from its two nodes alone. The profile is v₀ w₀ + v₁ w₁
/// with weights sinh γ(L − x) / sinh γL and sinh γx / sinh γL, each between 0 and its
/// straight line's, (L − x)/L and x/L: so it lies between the chords of its nodes' negative
/// and positive parts, which are straight. Holds for any γ, without leakage too (then it is
/// the chord).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Chords {
    x0_m: f64,
    /// 1/L (0 for a stretch of no length).
    inv_m: f64,
    /// Each chord's value at the first node and its rise to the second (V).
    up: (f64, f64),
    down: (f64, f64),
    /// Twice a stretch's own margin: 1e-11 of its nodes' |potential|.
    margin: f64,
    /// Bounds over the whole stretch (V): its nodes and 0, widened by the margin (where
    /// positive the profile is convex, where negative concave).
    whole: (f64, f64),
}

impl Chords {
    /// The chords of the stretch from `start` to `end`, each as (m, V).
    pub fn new((x0_m, v0): (f64, f64), (x1_m, v1): (f64, f64)) -> Chords {
        let len = x1_m - x0_m;
        let (up0, up1) = (if v0 > 0.0 { v0 } else { 0.0 }, if v1 > 0.0 { v1 } else { 0.0 });
        let (down0, down1) = (v0 - up0, v1 - up1);
        let margin = 2e-11 * if v0.abs() > v1.abs() { v0.abs() } else { v1.abs() };
        Chords {
            x0_m,
            inv_m: if len > 0.0 { 1.0 / len } else { 0.0 },
            up: (up0, up1 - up0),
            down: (down0, down1 - down0),
            margin,
            whole: (if down0 < down1 { down0 } else { down1 } - margin, if up0 > up1 { up0 } else { up1 } + margin),
        }
    }

    /// Bounds (V) of the profile over the whole stretch: wider than
    /// [`bounds_v`](Self::bounds_v)'s anywhere, and cheaper.
    #[inline]
    pub fn whole_v(&self) -> (f64, f64) {
        self.whole
    }

    /// Bounds (V) of the profile over `xa_m..xb_m` (clamped to the stretch), widened by more
    /// than the rounding of [`RailStretch`]'s evaluations: each chord is straight, its
    /// highest (lowest) at the end towards its higher (lower) node.
    #[inline]
    pub fn bounds_v(&self, xa_m: f64, xb_m: f64) -> (f64, f64) {
        let fraction = |x: f64| {
            let f = (x - self.x0_m) * self.inv_m;
            if f > 1.0 {
                1.0
            } else if f > 0.0 {
                f
            } else {
                0.0
            }
        };
        let (fa, fb) = (fraction(xa_m), fraction(xb_m));
        let hi = self.up.0 + (if self.up.1 > 0.0 { fb } else { fa }) * self.up.1;
        let lo = self.down.0 + (if self.down.1 < 0.0 { fb } else { fa }) * self.down.1;
        (lo - self.margin, hi + self.margin)
    }
}

/// A stretch's π shunt at each end (S, as [`shunt_s`]) and what leaves it for earth: the
/// current leaving the rails where they are above earth, ∫ g·max(v, 0) dx (A), and the loss
/// in the leakage, ∫ g·v² dx (W).
#[cfg(test)]
pub(crate) fn stretch_leakage(v0: f64, v1: f64, r_per_m: f64, g_per_m: f64, len_m: f64) -> (f64, f64, f64) {
    StretchLeak::new(r_per_m, g_per_m, len_m, Theta::of(r_per_m, g_per_m, len_m)).at(v0, v1)
}

/// What a stretch's leakage integrals take from its length alone: made once per stretch
/// (for a span without vehicles once), then [`at`](Self::at) its nodes' potentials. Every
/// hyperbolic function of θ comes from its one e^θ − 1 where 0 < θ < 20.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct StretchLeak {
    /// Whether it leaks (g > 0 and a length): else only its shunt, 0.
    leaks: bool,
    /// G = gL (S), θ and its hyperbolic functions where 0 < θ < 20.
    big_g: f64,
    t: f64,
    hyper: Option<Hyperbolic>,
    /// tanh(θ/2)/θ (1/2 at θ = 0): (1/L) ∫₀ᴸ v dx = (v₀ + v₁)·tanh(θ/2)/θ.
    mean_factor: f64,
    shunt: f64,
    /// [`loss_coefficients`].
    loss: (f64, f64),
}

impl StretchLeak {
    /// The stretch of `len_m` of a return with `r_per_m` and `g_per_m`, whose θ is `th`.
    pub(crate) fn new(r_per_m: f64, g_per_m: f64, len_m: f64, th: Theta) -> StretchLeak {
        if g_per_m == 0.0 || len_m <= 0.0 {
            return StretchLeak { shunt: shunt_s(r_per_m, g_per_m, len_m), ..Default::default() };
        }
        let (big_g, t, hyper) = (g_per_m * len_m, th.t, th.hyperbolic());
        let mean_factor = mean_factor(t, hyper);
        // The shunt is G·tanh(θ/2)/θ.
        let shunt = if t == 0.0 { 0.5 * big_g } else { big_g * mean_factor };
        StretchLeak { leaks: true, big_g, t, hyper, mean_factor, shunt, loss: loss_coefficients(t, hyper) }
    }

    /// (its π shunt at each end (S), its stray current (A), its loss (W)) with its nodes at
    /// `v0` and `v1` (V).
    #[inline]
    pub(crate) fn at(&self, v0: f64, v1: f64) -> (f64, f64, f64) {
        if !self.leaks {
            return (self.shunt, 0.0, 0.0);
        }
        // Nodes of one sign without the crossing's call: positive_mean's first two cases.
        let mean = if v0 >= 0.0 && v1 >= 0.0 {
            (v0 + v1) * self.mean_factor
        } else if v0 <= 0.0 && v1 <= 0.0 {
            0.0
        } else {
            positive_mean(v0, v1, self.t, self.mean_factor, self.hyper)
        };
        (self.shunt, self.big_g * mean, loss_w(self.big_g, self.loss, v0, v1))
    }
}

/// A segment's (stray current (A), loss (W)) with its nodes at `v0` and `v1` (V), its
/// G = gL `big_g` (S), θ `th` and π shunt `shunt_s` (S, as [`shunt_s`]): those of
/// [`StretchLeak::at`] to rounding, without a [`StretchLeak`] made. Where the profile does
/// not cross 0 its stray current is its net leakage, the π's shunt·(v₀ + v₁); θ's
/// hyperbolic functions are made only where the loss (θ from [`SERIES_THETA`]) or a
/// crossing needs them.
pub(crate) fn segment_leakage(big_g: f64, th: Theta, shunt_s: f64, v0: f64, v1: f64) -> (f64, f64) {
    if big_g <= 0.0 {
        return (0.0, 0.0);
    }
    let t = th.t;
    let crossing = (v0 < 0.0 && v1 > 0.0) || (v0 > 0.0 && v1 < 0.0);
    let hyper = if t >= SERIES_THETA || crossing { th.hyperbolic() } else { None };
    let loss = loss_w(big_g, loss_coefficients(t, hyper), v0, v1);
    let stray = if crossing {
        big_g * positive_mean(v0, v1, t, mean_factor(t, hyper), hyper)
    } else if v0 >= 0.0 && v1 >= 0.0 {
        shunt_s * (v0 + v1)
    } else {
        0.0
    };
    (stray, loss)
}

/// The loss in a stretch's leakage (W) of G = gL `big_g` (S) with the coefficients
/// `(a, b)` of [`loss_coefficients`] and its nodes at `v0` and `v1` (V); never below 0
/// (rounding where the nodes are opposite).
#[inline]
fn loss_w(big_g: f64, (a, b): (f64, f64), v0: f64, v1: f64) -> f64 {
    (big_g * ((v0 * v0 + v1 * v1) * a + 2.0 * v0 * v1 * b)).max(0.0)
}

/// tanh(θ/2)/θ (1/2 at θ = 0), from θ's hyperbolic functions where given.
fn mean_factor(t: f64, hyper: Option<Hyperbolic>) -> f64 {
    match hyper {
        Some(h) => h.tanh_half / t,
        None if t == 0.0 => 0.5,
        None => (0.5 * t).tanh() / t,
    }
}

/// sinh θ, cosh θ and tanh(θ/2) of 0 < θ < 20, from e^θ − 1 (no cancellation at small θ).
#[derive(Debug, Clone, Copy)]
struct Hyperbolic {
    sinh: f64,
    cosh: f64,
    tanh_half: f64,
}

impl Hyperbolic {
    /// From `em` = e^θ − 1.
    #[inline]
    fn of_exp_m1(em: f64) -> Hyperbolic {
        let (e, em2) = (1.0 + em, em * (em + 2.0));
        Hyperbolic { sinh: 0.5 * em2 / e, cosh: 1.0 + 0.5 * em * em / e, tanh_half: em / (em + 2.0) }
    }
}

/// (A, B) of ∫₀ᴸ v² dx = L·((v₀² + v₁²)·A + 2 v₀ v₁·B): 1/3 and 1/6 on a straight line.
fn loss_coefficients(t: f64, hyper: Option<Hyperbolic>) -> (f64, f64) {
    if t < SERIES_THETA {
        let t2 = t * t;
        let a = 1.0 / 3.0 + t2 * (-2.0 / 45.0 + t2 * (2.0 / 315.0 + t2 * (-4.0 / 4725.0 + t2 * 2.0 / 18711.0)));
        let b =
            1.0 / 6.0 + t2 * (-7.0 / 180.0 + t2 * (31.0 / 5040.0 + t2 * (-127.0 / 151200.0 + t2 * 73.0 / 684288.0)));
        return (a, b);
    }
    let (sh, coth) = match hyper {
        Some(h) => (h.sinh, h.cosh / h.sinh),
        None => (t.sinh(), 1.0 / t.tanh()),
    };
    (coth / (2.0 * t) - 0.5 / (sh * sh), (coth - 1.0 / t) / (2.0 * sh))
}

/// (1/L) ∫₀ᴸ max(v, 0) dx for the profile of [`potential`] with θ = `t` (V), given
/// tanh(θ/2)/θ (`mean_factor`, 1/2 at θ = 0) and, where 0 < θ < 20, its hyperbolic
/// functions. The profile crosses zero at most once (where it is positive it is convex,
/// where negative concave).
fn positive_mean(v0: f64, v1: f64, t: f64, mean_factor: f64, hyper: Option<Hyperbolic>) -> f64 {
    if v0 >= 0.0 && v1 >= 0.0 {
        return (v0 + v1) * mean_factor;
    }
    if v0 <= 0.0 && v1 <= 0.0 {
        return 0.0;
    }
    // The part from 0 to the zero at φ = γx₀ (the side of v₀).
    let part0 = if t == 0.0 {
        // Linear: a triangle of height v₀ over the fraction v₀/(v₀ − v₁).
        0.5 * v0 * v0 / (v0 - v1)
    } else {
        let ratio = match hyper {
            Some(h) => h.sinh / (v0 * h.cosh - v1),
            None => t.tanh() / (v0 - v1 / t.cosh()),
        };
        // tanh φ, 0 < φ <= θ.
        let x = v0 * ratio;
        match hyper {
            Some(_) if t < ALGEBRAIC_THETA => {
                // From 0 to its zero the profile is v₀ sinh(φ − γx) / sinh φ (v₀ at 0, 0 at
                // φ): its integral is v₀ tanh(φ/2) / γ, tanh(φ/2) = x / (1 + √(1 − x²)). One
                // square root; its error from x's rounding grows as 1/cosh²φ falls, so not
                // for larger θ.
                v0 * (x / (1.0 + ((1.0 - x) * (1.0 + x)).sqrt())) / t
            }
            _ => {
                // ∫₀^{x₀} v dx · γ sinh θ = v₀ (cosh θ − cosh(θ − φ)) + v₁ (cosh φ − 1), written
                // without the cancellation of the differences of cosines: 2 sinh(φ/2) (v₀ r₀ +
                // v₁ r₁) with r₀ = sinh(θ − φ/2) / sinh θ and r₁ = sinh(φ/2) / sinh θ; it does
                // not move with φ's rounding (the profile is 0 there).
                let phi = x.atanh();
                let s = (0.5 * phi).sinh();
                let (r0, r1) = match hyper {
                    Some(h) => ((t - 0.5 * phi).sinh() / h.sinh, s / h.sinh),
                    None => (sinh_ratio(t - 0.5 * phi, t), sinh_ratio(0.5 * phi, t)),
                };
                2.0 * s * (v0 * r0 + v1 * r1) / t
            }
        }
    };
    if v0 > 0.0 {
        part0
    } else {
        (v0 + v1) * mean_factor - part0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The profile integrated by the midpoint rule on a fine grid.
    fn numeric(v0: f64, v1: f64, r: f64, g: f64, len: f64) -> (f64, f64, f64) {
        let n = 200_000;
        let dx = len / n as f64;
        let (mut pos, mut sq, mut all) = (0.0, 0.0, 0.0);
        for i in 0..n {
            let v = potential(v0, v1, r, g, len, (i as f64 + 0.5) * dx);
            pos += g * v.max(0.0) * dx;
            sq += g * v * v * dx;
            all += g * v * dx;
        }
        (pos, sq, all)
    }

    #[test]
    fn integrals_match_quadrature() {
        // θ from 1e-4 (a short segment) to 8 (a long, well-leaking span).
        for &(r, g, len) in &[(2e-5, 2.5e-3, 2.0), (2e-5, 2.5e-3, 2000.0), (1e-4, 1e-2, 8000.0), (3e-5, 5e-4, 700.0)] {
            for &(v0, v1) in &[(40.0, 15.0), (-30.0, 55.0), (60.0, -20.0), (-10.0, -70.0), (5.0, 5.0)] {
                let (shunt, pos, loss) = stretch_leakage(v0, v1, r, g, len);
                assert!((shunt - shunt_s(r, g, len)).abs() <= 1e-14 * shunt, "shunt {shunt} at {r} {g} {len}");
                let (npos, nloss, nall) = numeric(v0, v1, r, g, len);
                let tol = |x: f64| 1e-6 * x.abs().max(1e-9);
                assert!((pos - npos).abs() <= tol(npos), "stray {pos} vs {npos} at {r} {g} {len} {v0} {v1}");
                assert!((loss - nloss).abs() <= tol(nloss), "loss {loss} vs {nloss}");
                // The net leakage is the π's: shunt · (v₀ + v₁).
                let net = shunt_s(r, g, len) * (v0 + v1);
                assert!((net - nall).abs() <= tol(nall), "net {net} vs {nall}");
            }
        }
    }

    #[test]
    fn a_segment_leaks_as_its_stretch() {
        // θ below and above SERIES_THETA; nodes of one sign, of both, and at 0.
        let (r, g) = (2e-5, 2.5e-3);
        for len in [0.0, 5.0, 300.0, 2000.0, 9000.0] {
            let th = Theta::of(r, g, len);
            let (_, shunt) = pi_s(r, g, len, th);
            for (v0, v1) in [(40.0, 15.0), (-30.0, 55.0), (60.0, -20.0), (-10.0, -70.0), (0.0, 8.0), (-3.0, 0.0)] {
                let (_, stray, loss) = stretch_leakage(v0, v1, r, g, len);
                let (seg_stray, seg_loss) = segment_leakage(g * len, th, shunt, v0, v1);
                let scale = g * len * (v0.abs() + v1.abs());
                assert!((seg_stray - stray).abs() <= 1e-14 * scale, "stray {seg_stray} vs {stray} at {len} m");
                assert_eq!(seg_loss, loss, "loss at {len} m, {v0} {v1}");
            }
        }
    }

    #[test]
    fn a_crossing_by_square_roots_is_the_one_by_atanh() {
        // θ below ALGEBRAIC_THETA; zeros near either end and inside.
        let (r, g) = (2e-5, 2.5e-3);
        for len in [5.0, 300.0, 2000.0, 4400.0] {
            let t = theta(r, g, len);
            assert!(t < ALGEBRAIC_THETA);
            for (v0, v1) in [(40.0, -15.0), (-30.0, 55.0), (0.01, -70.0), (-60.0, 1e-3), (7.0, -7.0)] {
                // The stray current with the zero at φ = atanh(tanh φ), by sinh.
                let (sh, ch) = (t.sinh(), t.cosh());
                let phi = (v0 * sh / (v0 * ch - v1)).atanh();
                let s = (0.5 * phi).sinh();
                let part0 = 2.0 * s * (v0 * (t - 0.5 * phi).sinh() / sh + v1 * s / sh) / t;
                let mean = (0.5 * t).tanh() / t;
                let want = g * len * if v0 > 0.0 { part0 } else { (v0 + v1) * mean - part0 };
                let (_, stray, _) = stretch_leakage(v0, v1, r, g, len);
                // To rounding of the stretch's scale (a zero near the far end cancels in both).
                let scale = g * len * (v0.abs() + v1.abs());
                assert!((stray - want).abs() <= 1e-14 * scale, "{stray} vs {want} at {len} m, {v0} {v1}");
            }
        }
    }

    #[test]
    fn pi_is_the_two_port() {
        // Ends at v0 and v1: the current into end 0 from the π equals −dv/dx / r at x = 0.
        let (r, g, len) = (2e-5, 2.5e-3, 3000.0);
        let (v0, v1) = (50.0, -10.0);
        let i_pi = series_s(r, g, len) * (v0 - v1) + shunt_s(r, g, len) * v0;
        let h = 1e-3;
        let dv = (potential(v0, v1, r, g, len, h) - potential(v0, v1, r, g, len, 0.0)) / h;
        let i_line = -dv / r;
        assert!((i_pi - i_line).abs() < 1e-4 * i_pi.abs(), "{i_pi} vs {i_line}");
        // g = 0: exactly the resistance, no shunt.
        assert_eq!(series_s(r, 0.0, len), 1.0 / (r * len));
        assert_eq!(shunt_s(r, 0.0, len), 0.0);
        // r = 0: the shunt lumped.
        assert_eq!(shunt_s(0.0, g, len), 0.5 * g * len);
        // Both at once: the same to rounding; without leakage exactly.
        for len in [1.0, 300.0, 3000.0, 40_000.0] {
            let (series, shunt) = pi_s(r, g, len, Theta::of(r, g, len));
            assert!((series - series_s(r, g, len)).abs() <= 1e-14 * series, "series at {len} m");
            assert!((shunt - shunt_s(r, g, len)).abs() <= 1e-14 * shunt, "shunt at {len} m");
            assert_eq!(pi_s(r, 0.0, len, Theta::of(r, 0.0, len)), (1.0 / (r * len), 0.0));
        }
    }

    #[test]
    fn a_stretch_range_is_its_profile_range() {
        // θ from 0.002 to 12; nodes of one sign (an interior extremum) and of both.
        for &(r, g, len) in &[(2e-5, 2.5e-3, 10.0), (2e-5, 2.5e-3, 2000.0), (1e-4, 1e-2, 1200.0)] {
            for &(v0, v1) in &[(40.0, 15.0), (-30.0, 55.0), (-10.0, -70.0), (5.0, 5.0)] {
                let t = RailStretch::new((100.0, v0), (100.0 + len, v1), r, g);
                assert!(t.gamma_per_m() > 0.0);
                for &(fa, fb) in &[(0.0, 1.0), (0.1, 0.4), (0.45, 0.55), (0.7, 1.0)] {
                    let (xa, xb) = (100.0 + fa * len, 100.0 + fb * len);
                    let (lo, hi) = t.range_v(xa, xb);
                    let (mut seen_lo, mut seen_hi) = (f64::INFINITY, f64::NEG_INFINITY);
                    for i in 0..=20_000 {
                        let x = xa + (xb - xa) * i as f64 / 20_000.0;
                        let v = t.potential_v(x);
                        let want = potential(v0, v1, r, g, len, x - 100.0);
                        assert!((v - want).abs() < 1e-12 * (v0.abs() + v1.abs()), "{v} vs {want}");
                        (seen_lo, seen_hi) = (seen_lo.min(v), seen_hi.max(v));
                    }
                    let tol = 1e-9 * (v0.abs() + v1.abs());
                    assert!(lo <= seen_lo && hi >= seen_hi, "{lo}..{hi} holds {seen_lo}..{seen_hi}");
                    assert!(seen_lo - lo < tol && hi - seen_hi < tol, "{lo}..{hi} is {seen_lo}..{seen_hi}");
                }
            }
        }
    }
}
