//! Decimal text of floats for the CSV outputs: exactly the bytes of Rust's `Display` (`{v}`:
//! the shortest digits that read back to the same bits, never in exponent notation), built from
//! `ryu`'s shortest digits instead of going through `core::fmt` (issue 15: a trace has about
//! 4 400 numbers, and `write!` spent some 800 instructions on each). The two choose the same
//! digits (the shortest that read back, the closest among them) except at exact halfway ties,
//! which are detected and left to `Display`; the tests compare the two over 800 k values.

use std::fmt::Write;

/// Appends `v` to `out` exactly as `write!(out, "{v}")` would: `-` for negative values (also
/// −0), the integer digits (at least one), and `.` with the fraction digits only when there are
/// any. Non-finite values (`NaN`, `inf`, `-inf`), magnitudes outside ryu's decimal range and
/// halfway ties go through `Display` itself.
pub fn push_f64(out: &mut String, v: f64) {
    let mut buf = ryu::Buffer::new();
    match shortest_positional(&mut buf, v) {
        Some(text) => out.push_str(text),
        None => {
            let _ = write!(out, "{v}");
        }
    }
}

/// ryu's text of `v` where it is `Display`'s: finite, in ryu's decimal range (magnitudes from
/// 1e-5 to 1e16, where trace values live), the `.0` it gives integers dropped, and not exactly
/// halfway between the two closest shortest candidates, where ryu rounds the last digit to even
/// and `Display` up (0x42eecca2762eb774 = 270913982526907.625: ryu `…907.62`, `Display`
/// `…907.63`). None for the rest, which [`push_f64`] leaves to `Display`.
fn shortest_positional(buf: &mut ryu::Buffer, v: f64) -> Option<&str> {
    if !v.is_finite() {
        return None;
    }
    let text = buf.format_finite(v);
    if text.contains('e') {
        return None;
    }
    let text = text.strip_suffix(".0").unwrap_or(text);
    let fraction_digits = text.find('.').map_or(0, |point| text.len() - point - 1);
    (fraction_bits(v) != fraction_digits + 1).then_some(text)
}

/// The number of binary digits after the point of finite `v` (0 for integers), which is also
/// the number of decimal digits after the point of its exact value (the last one a 5). A shortest
/// text with one digit fewer after the point may be a halfway tie.
fn fraction_bits(v: f64) -> usize {
    let bits = v.to_bits();
    let biased = ((bits >> 52) & 0x7ff) as i64;
    let field = bits & ((1u64 << 52) - 1);
    let (mantissa, exponent) = if biased == 0 {
        (field, -1074)
    } else {
        (field | (1u64 << 52), biased - 1075)
    };
    if mantissa == 0 {
        return 0;
    }
    let exponent = exponent + i64::from(mantissa.trailing_zeros());
    usize::try_from(-exponent).unwrap_or(0)
}

/// The text of `v` as [`push_f64`] writes it.
pub fn f64_text(v: f64) -> String {
    let mut out = String::with_capacity(24);
    push_f64(&mut out, v);
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// A xorshift generator's successive states (deterministic test inputs).
    fn xorshift(seed: u64) -> impl FnMut() -> u64 {
        let mut x = seed;
        move || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x
        }
    }

    fn check(v: f64) {
        assert_eq!(f64_text(v), format!("{v}"), "bits {:#018x}", v.to_bits());
    }

    #[test]
    fn special_values_match_display_issue15() {
        for v in [
            0.0,
            -0.0,
            1.0,
            -1.0,
            0.1,
            0.5,
            1.5,
            10.0,
            100.0,
            1e15,
            1e16,
            1e17,
            1e21,
            1e22,
            1e300,
            f64::MAX,
            f64::MIN,
            f64::MIN_POSITIVE,
            f64::MIN_POSITIVE / 3.0,
            f64::from_bits(1),
            -f64::from_bits(1),
            f64::EPSILON,
            1e-5,
            1e-6,
            1e-7,
            1.2345e-7,
            123456.789,
            0.000123,
            9007199254740993.0,
            f64::from_bits(0x42ee_cca2_762e_b774),
            0.125,
            2.5,
            1.0e15 + 0.5,
            std::f64::consts::PI,
            -std::f64::consts::E * 1e-12,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ] {
            check(v);
        }
    }

    #[test]
    fn every_bit_pattern_sample_matches_display_issue15() {
        // 400 k patterns spread over the whole bit range (all exponents, both signs), plus
        // their neighbours, whose shortest digits are the hardest to get right.
        let mut next = xorshift(0x9E37_79B9_7F4A_7C15);
        for _ in 0..200_000 {
            let x = next();
            check(f64::from_bits(x));
            check(f64::from_bits(x.wrapping_add(1)));
        }
    }

    #[test]
    fn halfway_ties_match_display_issue15() {
        // Values with few binary digits after the point at the magnitudes where the shortest
        // text has 16–17 digits: their exact decimal ends one digit after a shortest candidate.
        let mut next = xorshift(0x2545_F491_4F6C_DD1D);
        for _ in 0..200_000 {
            let x = next();
            let k = (x % 12) as i32;
            let m = (x >> 11) as f64;
            check(m / 2f64.powi(k));
            check(-m / 2f64.powi(k + 2));
        }
    }

    proptest! {
        #[test]
        fn decimals_and_integers_match_display_issue15(m in -10_000_000_000i64..10_000_000_000, k in 0u32..20) {
            // Numbers as a trace holds them: short decimals at every scale.
            check(m as f64 / 10f64.powi(k as i32));
            check(m as f64 * 10f64.powi(k as i32));
        }
    }
}
