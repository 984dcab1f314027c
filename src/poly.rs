//! Quartic and quintic polynomials for Frenet trajectory generation (Werling et al. 2010;
//! planner-spec 4.2), evaluated with their first three derivatives.

/// Value and first three time derivatives of a polynomial at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Derivs {
    pub value: f64,
    pub first: f64,
    pub second: f64,
    pub third: f64,
}

/// A polynomial of degree ≤ 5 in time, `Σ c_i t^i`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Poly5 {
    pub c: [f64; 6],
}

impl Poly5 {
    /// Quintic from (x0, v0, a0) at t = 0 to (x1, v1, a1) at t = `horizon_s` (closed form).
    pub fn quintic(x0: f64, v0: f64, a0: f64, x1: f64, v1: f64, a1: f64, horizon_s: f64) -> Self {
        let t = horizon_s;
        let t2 = t * t;
        let t3 = t2 * t;
        let h = x1 - x0 - v0 * t - a0 * t2 / 2.0;
        let hv = v1 - v0 - a0 * t;
        let ha = a1 - a0;
        let c3 = (10.0 * h - 4.0 * hv * t + ha * t2 / 2.0) / t3;
        let c4 = (-15.0 * h + 7.0 * hv * t - ha * t2) / (t3 * t);
        let c5 = (6.0 * h - 3.0 * hv * t + ha * t2 / 2.0) / (t3 * t2);
        Poly5 {
            c: [x0, v0, a0 / 2.0, c3, c4, c5],
        }
    }

    /// Quartic from (x0, v0, a0) at t = 0 to end velocity `v1` and end acceleration `a1` at
    /// t = `horizon_s` (velocity keeping; the end position is free).
    pub fn quartic(x0: f64, v0: f64, a0: f64, v1: f64, a1: f64, horizon_s: f64) -> Self {
        let t = horizon_s;
        let hv = v1 - v0 - a0 * t;
        let ha = a1 - a0;
        let c3 = hv / (t * t) - ha / (3.0 * t);
        let c4 = ha / (4.0 * t * t) - hv / (2.0 * t * t * t);
        Poly5 {
            c: [x0, v0, a0 / 2.0, c3, c4, 0.0],
        }
    }

    /// Value and derivatives at time `t` [s].
    #[inline]
    pub fn eval(&self, t: f64) -> Derivs {
        let [c0, c1, c2, c3, c4, c5] = self.c;
        let t2 = t * t;
        let t3 = t2 * t;
        let t4 = t3 * t;
        let t5 = t4 * t;
        Derivs {
            value: c0 + c1 * t + c2 * t2 + c3 * t3 + c4 * t4 + c5 * t5,
            first: c1 + 2.0 * c2 * t + 3.0 * c3 * t2 + 4.0 * c4 * t3 + 5.0 * c5 * t4,
            second: 2.0 * c2 + 6.0 * c3 * t + 12.0 * c4 * t2 + 20.0 * c5 * t3,
            third: 6.0 * c3 + 24.0 * c4 * t + 60.0 * c5 * t2,
        }
    }
}

impl Poly5 {
    /// The largest |first derivative| and |second derivative| over [0, `horizon_s`], found
    /// analytically (endpoints and interior stationary points), not only at samples. Used to
    /// check kinematic limits between samples (issue 10: a one-sample path passed them all).
    pub fn abs_max_first_second(&self, horizon_s: f64) -> (f64, f64) {
        let [_, c1, c2, c3, c4, c5] = self.c;
        // v(t) = c1 + 2c2 t + 3c3 t² + 4c4 t³ + 5c5 t⁴; a(t) = v'(t); j(t) = a'(t).
        let v = [c1, 2.0 * c2, 3.0 * c3, 4.0 * c4, 5.0 * c5];
        let a = [2.0 * c2, 6.0 * c3, 12.0 * c4, 20.0 * c5];
        let j = [6.0 * c3, 24.0 * c4, 60.0 * c5];
        let horizon = horizon_s.max(0.0);
        // Stationary points of a: roots of the quadratic j, in (0, horizon), sorted.
        let mut a_points = [0.0, horizon, horizon, horizon];
        let mut n = 1;
        let (roots, count) = quadratic_roots(j);
        for &t in &roots[..count] {
            if t > 0.0 && t < horizon {
                a_points[n] = t;
                n += 1;
            }
        }
        a_points[n] = horizon;
        n += 1;
        a_points[..n].sort_by(f64::total_cmp);
        let a_max = a_points[..n].iter().map(|&t| horner(&a, t).abs()).fold(0.0, f64::max);
        // Stationary points of v: roots of the cubic a, bracketed between the stationary
        // points of a (a is monotone between them) and refined by bisection.
        let mut v_max = a_points[..n].iter().map(|&t| horner(&v, t).abs()).fold(0.0, f64::max);
        for w in a_points[..n].windows(2) {
            if let Some(t) = bisect_root(&a, w[0], w[1]) {
                v_max = v_max.max(horner(&v, t).abs());
            }
        }
        (v_max, a_max)
    }

    /// The largest |third derivative| (jerk, a quadratic) and |fourth derivative| (snap, a line)
    /// over [0, `horizon_s`], in closed form. With them, the largest |first| and |second|
    /// derivative between samples h apart exceeds the largest sampled one by at most
    /// jerk·h²/8 and snap·h²/8 (the interpolation error bound), a cheap test of whether
    /// [`Poly5::abs_max_first_second`] is needed at all.
    pub fn abs_max_third_fourth(&self, horizon_s: f64) -> (f64, f64) {
        let [_, _, _, c3, c4, c5] = self.c;
        let horizon = horizon_s.max(0.0);
        let j = [6.0 * c3, 24.0 * c4, 60.0 * c5];
        let snap = |t: f64| 24.0 * c4 + 120.0 * c5 * t;
        let mut jerk_max = horner(&j, 0.0).abs().max(horner(&j, horizon).abs());
        if c5 != 0.0 {
            let vertex = -c4 / (5.0 * c5);
            if vertex > 0.0 && vertex < horizon {
                jerk_max = jerk_max.max(horner(&j, vertex).abs());
            }
        }
        (jerk_max, snap(0.0).abs().max(snap(horizon).abs()))
    }
}

/// Σ c_i t^i by Horner's rule.
fn horner(c: &[f64], t: f64) -> f64 {
    c.iter().rev().fold(0.0, |acc, &ci| acc * t + ci)
}

/// Real roots of c0 + c1 t + c2 t² (none when degenerate and constant), and how many.
fn quadratic_roots([c0, c1, c2]: [f64; 3]) -> ([f64; 2], usize) {
    if c2 == 0.0 {
        return if c1 == 0.0 { ([0.0; 2], 0) } else { ([-c0 / c1, 0.0], 1) };
    }
    let disc = c1 * c1 - 4.0 * c2 * c0;
    if disc < 0.0 {
        return ([0.0; 2], 0);
    }
    let q = -0.5 * (c1 + c1.signum() * disc.sqrt());
    if q == 0.0 {
        ([0.0, 0.0], 1)
    } else {
        ([q / c2, c0 / q], 2)
    }
}

/// A root of the polynomial `c` in [lo, hi] when it changes sign there (c is monotone on the
/// interval), by bisection to the resolution of f64.
fn bisect_root(c: &[f64], lo: f64, hi: f64) -> Option<f64> {
    let (mut lo, mut hi) = (lo, hi);
    let (f_lo, f_hi) = (horner(c, lo), horner(c, hi));
    if !(f_lo.is_finite() && f_hi.is_finite()) || f_lo.signum() == f_hi.signum() && f_lo != 0.0 {
        return None;
    }
    let rising = f_hi > f_lo;
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if (horner(c, mid) > 0.0) == rising {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    Some(0.5 * (lo + hi))
}

/// Powers t, t², t³, t⁴, t⁵ of one sample time, computed as [`Poly5::eval`] computes them.
pub type TimePowers = [f64; 5];

/// The powers of `t` [s] for [`Prepared::eval`].
#[inline]
pub fn time_powers(t: f64) -> TimePowers {
    let t2 = t * t;
    let t3 = t2 * t;
    let t4 = t3 * t;
    let t5 = t4 * t;
    [t, t2, t3, t4, t5]
}

/// The powers ([`time_powers`]) of a grid of sample times, one column per power, so that a
/// polynomial is evaluated at many samples in straight loops over the columns
/// ([`Prepared::fill`]), which the compiler vectorises.
#[derive(Debug, Clone, Default)]
pub struct PowerColumns {
    /// t, t², t³, t⁴, t⁵ of every sample time, then padding up to [`padded_len`] of them (the
    /// powers of the last time again), so that a fill may run whole blocks of [`FILL_BLOCK`].
    columns: [Vec<f64>; 5],
    /// `sums[m]`: Σ t^j over the first m sample times, j = 1..5, each summed in sample order
    /// (for [`Prepared::abs_sum_lower_bounds`]).
    sums: Vec<TimePowers>,
}

/// The samples a vectorised fill computes at once (four with AVX2).
pub const FILL_BLOCK: usize = 4;

/// `n` rounded up to whole [`FILL_BLOCK`]s: the samples a fill of `n` samples may compute, for
/// rows long enough ([`PowerColumns`] is), without the loop's scalar remainder.
#[inline]
pub fn padded_len(n: usize) -> usize {
    n.next_multiple_of(FILL_BLOCK)
}

impl PowerColumns {
    /// The columns of the sample times `times` [s], padded to [`padded_len`] samples.
    pub fn new(times: &[f64]) -> Self {
        let mut columns: [Vec<f64>; 5] = Default::default();
        let padding = times.last().copied().unwrap_or(0.0);
        let padded = times
            .iter()
            .chain(std::iter::repeat_n(&padding, padded_len(times.len()) - times.len()));
        for &t in padded {
            for (column, power) in columns.iter_mut().zip(time_powers(t)) {
                column.push(power);
            }
        }
        let mut sums = vec![[0.0; 5]];
        for k in 0..times.len() {
            let (last, powers) = (sums[k], columns.each_ref().map(|column| column[k]));
            sums.push(std::array::from_fn(|j| last[j] + powers[j]));
        }
        PowerColumns { columns, sums }
    }

    /// The powers of sample `k`.
    #[inline]
    pub fn at(&self, k: usize) -> TimePowers {
        self.columns.each_ref().map(|column| column[k])
    }
}

/// A polynomial with its derivative coefficients multiplied out, for evaluating many samples at
/// shared sample times: the same products in the same order as [`Poly5::eval`], so the same
/// values bit for bit (`2.0 * c2 * t` is `(2.0 * c2) * t`).
#[derive(Debug, Clone, Copy)]
pub struct Prepared {
    value: [f64; 6],
    first: [f64; 5],
    second: [f64; 4],
    third: [f64; 3],
}

impl Poly5 {
    pub fn prepared(&self) -> Prepared {
        let [_, c1, c2, c3, c4, c5] = self.c;
        Prepared {
            value: self.c,
            first: [c1, 2.0 * c2, 3.0 * c3, 4.0 * c4, 5.0 * c5],
            second: [2.0 * c2, 6.0 * c3, 12.0 * c4, 20.0 * c5],
            third: [6.0 * c3, 24.0 * c4, 60.0 * c5],
        }
    }
}

impl Prepared {
    /// Value and derivatives at the sample time whose powers are `p`.
    #[inline]
    pub fn eval(&self, p: &TimePowers) -> Derivs {
        let [t, t2, t3, t4, t5] = *p;
        let v = &self.value;
        let f = &self.first;
        let s = &self.second;
        let j = &self.third;
        Derivs {
            value: v[0] + v[1] * t + v[2] * t2 + v[3] * t3 + v[4] * t4 + v[5] * t5,
            first: f[0] + f[1] * t + f[2] * t2 + f[3] * t3 + f[4] * t4,
            second: s[0] + s[1] * t + s[2] * t2 + s[3] * t3,
            third: j[0] + j[1] * t + j[2] * t2,
        }
    }

    /// Writes value and derivatives at the first `rows[0].len()` sample times of `powers` into
    /// `rows` (value, first, second, third; each at least that long, and `powers` padded to
    /// [`padded_len`] at most): sample by sample the same arithmetic as [`Prepared::eval`], so
    /// the same values bit for bit. A length of whole [`FILL_BLOCK`]s runs no scalar remainder.
    #[inline]
    pub fn fill(&self, powers: &PowerColumns, rows: [&mut [f64]; 4]) {
        let [value, first, second, third] = rows;
        let n = value.len();
        let c = &powers.columns;
        let t = [&c[0][..n], &c[1][..n], &c[2][..n], &c[3][..n], &c[4][..n]];
        let (first, second, third) = (&mut first[..n], &mut second[..n], &mut third[..n]);
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2 (just detected), the one feature `fill_rows_avx2` enables.
            #[allow(unsafe_code)]
            unsafe {
                fill_rows_avx2(self, t, value, first, second, third)
            };
            return;
        }
        fill_rows(self, t, value, first, second, third);
    }
}

/// A row's sum over the samples ([`Prepared::abs_sum_lower_bounds`]): Σ_k Σ_j a_j·t_k^j as
/// Σ_j a_j·(Σ_k t_k^j), and the same with |a_j| (a bound of every rounding error's scale).
#[inline(always)]
fn row_sum<const R: usize>(a: &[f64; R], m: f64, sums: &TimePowers) -> (f64, f64) {
    let (mut sum, mut scale) = (a[0] * m, a[0].abs() * m);
    for (c, p) in a[1..].iter().zip(sums) {
        sum += c * p;
        scale += c.abs() * p;
    }
    (sum, scale)
}

impl Prepared {
    /// Lower bounds of Σ|v| of each row (value, first, second, third) over the first `m` samples
    /// of `powers` as [`Prepared::fill`] computes them and a sum in sample order from −0 adds
    /// them, without sampling: |Σ v| ≤ Σ|v|, and Σ v from the coefficients and the power sums.
    ///
    /// Rounding: with E = Σ_j |a_j|·Σ_k t_k^j (every power >= 0), each filled sample is within
    /// 11·2⁻⁵³·Σ_j |a_j|·t_k^j of the exact polynomial at its powers (six products, five sums),
    /// the power sums within 51·2⁻⁵³ relative (≤ 51 non-negative terms), the sum of products
    /// within 12·2⁻⁵³·E, and the published sum of |v| no less than (1 − 51·2⁻⁵³)·Σ|v|. Each
    /// bound is (|S| − 10⁻¹²·E)·(1 − 10⁻¹²), clamped at 0: its margins are about 100 times
    /// those errors for a grid of 51 samples (and above them up to several thousand samples),
    /// and cover its own three roundings. A NaN stays NaN.
    pub fn abs_sum_lower_bounds(&self, powers: &PowerColumns, m: usize) -> [f64; 4] {
        let sums = &powers.sums[m];
        let m = m as f64;
        let bound = |(sum, scale): (f64, f64)| {
            let b = (sum.abs() - 1e-12 * scale) * (1.0 - 1e-12);
            if b < 0.0 {
                0.0
            } else {
                b
            }
        };
        [
            bound(row_sum(&self.value, m, sums)),
            bound(row_sum(&self.first, m, sums)),
            bound(row_sum(&self.second, m, sums)),
            bound(row_sum(&self.third, m, sums)),
        ]
    }
}

/// [`Prepared::fill`] on rows and columns of one length: the same products and sums in the
/// same order for every sample, which a vectorised loop keeps lane by lane (Rust never fuses
/// a multiply and an add, so wider vectors change no bit). Not inlined: as separate arguments
/// the rows are known not to alias the columns, so the loop vectorises without run-time
/// overlap checks.
#[inline(never)]
fn fill_rows(
    p: &Prepared,
    t: [&[f64]; 5],
    value: &mut [f64],
    first: &mut [f64],
    second: &mut [f64],
    third: &mut [f64],
) {
    fill_rows_inline(p, t, [value, first, second, third]);
}

/// [`fill_rows`] compiled with AVX2 (four samples a vector instead of two). It enables no
/// fused multiply-add.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline(never)]
fn fill_rows_avx2(
    p: &Prepared,
    t: [&[f64]; 5],
    value: &mut [f64],
    first: &mut [f64],
    second: &mut [f64],
    third: &mut [f64],
) {
    fill_rows_inline(p, t, [value, first, second, third]);
}

/// The body of [`fill_rows`] and [`fill_rows_avx2`].
#[inline(always)]
fn fill_rows_inline(p: &Prepared, t: [&[f64]; 5], rows: [&mut [f64]; 4]) {
    let [t1, t2, t3, t4, t5] = t;
    let [value, first, second, third] = rows;
    let n = value.len();
    let (t1, t2, t3, t4, t5) = (&t1[..n], &t2[..n], &t3[..n], &t4[..n], &t5[..n]);
    let (first, second, third) = (&mut first[..n], &mut second[..n], &mut third[..n]);
    let ([v0, v1, v2, v3, v4, v5], [f0, f1, f2, f3, f4]) = (p.value, p.first);
    let ([s0, s1, s2, s3], [j0, j1, j2]) = (p.second, p.third);
    for k in 0..n {
        let (t, t2, t3, t4, t5) = (t1[k], t2[k], t3[k], t4[k], t5[k]);
        value[k] = v0 + v1 * t + v2 * t2 + v3 * t3 + v4 * t4 + v5 * t5;
        first[k] = f0 + f1 * t + f2 * t2 + f3 * t3 + f4 * t4;
        second[k] = s0 + s1 * t + s2 * t2 + s3 * t3;
        third[k] = j0 + j1 * t + j2 * t2;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// The bounds without sampling never exceed the sums of |v| of the filled samples in
        /// sample order from −0 (grids of 0.01–0.5 s steps, any number of leading samples),
        /// and are exact up to the margin for a row of one sign.
        #[test]
        fn abs_sum_lower_bounds_never_exceed_the_sample_order_sums_issue15(
            c in prop::array::uniform6(-1e3..1e3f64), scale in -6i32..3, dt in 0.01..0.5f64,
            len in 1usize..120, m_fraction in 0.0..=1.0f64,
        ) {
            let c = c.map(|x| x * 10f64.powi(scale));
            let times: Vec<f64> = (0..len).map(|k| k as f64 * dt).collect();
            let powers = PowerColumns::new(&times);
            let m = ((len as f64 * m_fraction) as usize).min(len);
            let p = Poly5 { c }.prepared();
            let n = padded_len(m);
            let mut rows = [vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]];
            let [a, b, d, e] = &mut rows;
            p.fill(&powers, [&mut a[..], &mut b[..], &mut d[..], &mut e[..]]);
            let bounds = p.abs_sum_lower_bounds(&powers, m);
            for (row, bound) in rows.iter().zip(bounds) {
                let sum = row[..m].iter().fold(-0.0, |acc, v| acc + v.abs());
                prop_assert!(bound <= sum, "{bound} > {sum}");
                if row[..m].iter().all(|&v| v >= 0.0) || row[..m].iter().all(|&v| v <= 0.0) {
                    let scale: f64 = row[..m].iter().map(|v| v.abs()).sum();
                    prop_assert!(sum - bound <= 1e-6 * scale + 1e-300, "{bound} vs {sum}");
                }
            }
        }

        #[test]
        fn quintic_meets_its_boundary_conditions(
            x0 in -50.0..50.0f64, v0 in -5.0..25.0f64, a0 in -5.0..5.0f64,
            x1 in -50.0..50.0f64, v1 in -5.0..25.0f64, a1 in -5.0..5.0f64, t in 0.1..8.0f64,
        ) {
            let p = Poly5::quintic(x0, v0, a0, x1, v1, a1, t);
            let s = p.eval(0.0);
            prop_assert_eq!((s.value, s.first, s.second), (x0, v0, a0));
            let e = p.eval(t);
            let tol = 1e-7 * (1.0 + x1.abs() + x0.abs() + v0.abs() * t + a0.abs() * t * t) / t.min(1.0).powi(2);
            prop_assert!((e.value - x1).abs() < tol, "x {} vs {}", e.value, x1);
            prop_assert!((e.first - v1).abs() < tol, "v {} vs {}", e.first, v1);
            prop_assert!((e.second - a1).abs() < tol, "a {} vs {}", e.second, a1);
        }

        #[test]
        fn quartic_meets_its_boundary_conditions(
            x0 in -50.0..50.0f64, v0 in -5.0..25.0f64, a0 in -5.0..5.0f64,
            v1 in -5.0..25.0f64, a1 in -5.0..5.0f64, t in 0.1..8.0f64,
        ) {
            let p = Poly5::quartic(x0, v0, a0, v1, a1, t);
            let s = p.eval(0.0);
            prop_assert_eq!((s.value, s.first, s.second), (x0, v0, a0));
            let e = p.eval(t);
            let tol = 1e-8 * (1.0 + v0.abs() + v1.abs() + a0.abs() * t) / t.min(1.0);
            prop_assert!((e.first - v1).abs() < tol);
            prop_assert!((e.second - a1).abs() < tol);
        }

        #[test]
        fn abs_max_between_samples_bounds_a_dense_scan(
            x0 in -50.0..50.0f64, v0 in -5.0..25.0f64, a0 in -5.0..5.0f64,
            x1 in -50.0..50.0f64, v1 in -5.0..25.0f64, a1 in -5.0..5.0f64, t in 0.1..8.0f64,
        ) {
            let p = Poly5::quintic(x0, v0, a0, x1, v1, a1, t);
            let (v_max, a_max) = p.abs_max_first_second(t);
            let (mut v_scan, mut a_scan) = (0.0f64, 0.0f64);
            for k in 0..=4000 {
                let d = p.eval(t * k as f64 / 4000.0);
                v_scan = v_scan.max(d.first.abs());
                a_scan = a_scan.max(d.second.abs());
            }
            // Never below the scan, and not above it by more than the scan's resolution.
            prop_assert!(v_max >= v_scan * (1.0 - 1e-12), "v {v_max} < scan {v_scan}");
            prop_assert!(a_max >= a_scan * (1.0 - 1e-12), "a {a_max} < scan {a_scan}");
            prop_assert!(v_max <= v_scan * (1.0 + 1e-4) + 1e-9, "v {v_max} >> scan {v_scan}");
            prop_assert!(a_max <= a_scan * (1.0 + 1e-3) + 1e-9, "a {a_max} >> scan {a_scan}");
        }

        #[test]
        fn the_interpolation_bound_covers_the_exact_maximum(
            x0 in -50.0..50.0f64, v0 in -5.0..25.0f64, a0 in -5.0..5.0f64,
            x1 in -50.0..50.0f64, v1 in -5.0..25.0f64, a1 in -5.0..5.0f64, t in 0.2..8.0f64,
        ) {
            let p = Poly5::quintic(x0, v0, a0, x1, v1, a1, t);
            let h = 0.1;
            let (mut v_s, mut a_s) = (p.eval(t).first.abs(), p.eval(t).second.abs());
            let mut k = 0.0;
            while k * h <= t {
                let d = p.eval(k * h);
                v_s = v_s.max(d.first.abs());
                a_s = a_s.max(d.second.abs());
                k += 1.0;
            }
            let (jerk, snap) = p.abs_max_third_fourth(t);
            let (v_max, a_max) = p.abs_max_first_second(t);
            let tol = 1e-9 * (1.0 + v_max + a_max);
            prop_assert!(v_max <= v_s + jerk * h * h / 8.0 + tol, "v {v_max} > bound");
            prop_assert!(a_max <= a_s + snap * h * h / 8.0 + tol, "a {a_max} > bound");
        }

        #[test]
        fn prepared_evaluation_is_bit_identical(
            c in proptest::array::uniform6(-1e3..1e3f64), t in 0.0..8.0f64,
        ) {
            let p = Poly5 { c };
            let (a, b) = (p.eval(t), p.prepared().eval(&time_powers(t)));
            prop_assert_eq!(
                [a.value, a.first, a.second, a.third].map(f64::to_bits),
                [b.value, b.first, b.second, b.third].map(f64::to_bits)
            );
        }
    }

    proptest! {
        #[test]
        fn filled_columns_are_bit_identical_to_eval_issue15(
            c in proptest::array::uniform6(-1e3..1e3f64), dt in 0.01..0.3f64, n in 0usize..64,
        ) {
            let times: Vec<f64> = (0..64).map(|k| k as f64 * dt).collect();
            let (poly, powers) = (Poly5 { c }.prepared(), PowerColumns::new(&times));
            let mut rows = vec![f64::NAN; 4 * 64];
            // The dispatched fill (AVX2 where the CPU has it), then the portable loop on its own.
            for portable in [false, true] {
                rows.fill(f64::NAN);
                let (value, rest) = rows.split_at_mut(64);
                let (first, rest) = rest.split_at_mut(64);
                let (second, third) = rest.split_at_mut(64);
                if portable {
                    let c = &powers.columns;
                    let t = [&c[0][..n], &c[1][..n], &c[2][..n], &c[3][..n], &c[4][..n]];
                    fill_rows(&poly, t, &mut value[..n], first, second, third);
                } else {
                    poly.fill(&powers, [&mut value[..n], first, second, third]);
                }
                for (k, &t) in times.iter().enumerate() {
                    let filled = [value[k], first[k], second[k], third[k]].map(f64::to_bits);
                    if k < n {
                        let e = poly.eval(&time_powers(t));
                        prop_assert_eq!(filled, [e.value, e.first, e.second, e.third].map(f64::to_bits));
                        prop_assert_eq!(powers.at(k), time_powers(t));
                    } else {
                        prop_assert!(filled.iter().all(|&b| f64::from_bits(b).is_nan()), "sample {} written", k);
                    }
                }
            }
        }
    }

    #[test]
    fn derivatives_match_finite_differences() {
        let p = Poly5::quintic(1.0, 2.0, 0.5, 30.0, 0.0, 0.0, 4.0);
        let h = 1e-5;
        for &t in &[0.3, 1.7, 3.2] {
            let (lo, mid, hi) = (p.eval(t - h), p.eval(t), p.eval(t + h));
            assert!(((hi.value - lo.value) / (2.0 * h) - mid.first).abs() < 1e-6);
            assert!(((hi.first - lo.first) / (2.0 * h) - mid.second).abs() < 1e-6);
            assert!(((hi.second - lo.second) / (2.0 * h) - mid.third).abs() < 1e-6);
        }
    }

    /// The one-sample stopping path of issue 10 (T = 0.1 s, 10 m ahead at 5 m/s): its speed and
    /// acceleration peak between the samples t = 0 and t = 0.1 s.
    #[test]
    fn a_one_sample_stop_exceeds_its_limits_between_samples() {
        let p = Poly5::quintic(0.0, 5.0, 0.0, 10.0, 0.0, 0.0, 0.1);
        let (v_max, a_max) = p.abs_max_first_second(0.1);
        let (start, end) = (p.eval(0.0), p.eval(0.1));
        assert!(start.first.abs() <= 5.0 + 1e-9 && end.first.abs() < 1e-6);
        assert!(v_max > 100.0, "peak speed {v_max}");
        assert!(a_max > 1000.0, "peak acceleration {a_max}");
    }
}
