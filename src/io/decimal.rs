//! Floats as text, fast: the form of `format!("{v}")` (Rust's `Display` for `f64`: the shortest
//! decimal that reads back to the same bits, never an exponent, no trailing `.0`), from the
//! shortest digits that [`zmij`] (the Żmij algorithm) finds about three times faster than
//! `Display`'s own algorithm and a third faster than ryu on an attitude row's values (for the
//! magnitudes zmij writes without an exponent; the rest goes to `Display`).
//! The attitude CSV writes 12 floats per row for every IMU sample, so this is most of the offline
//! tool's formatting time (BENCHMARKS.md).
//!
//! The two differ only where two shortest decimals are exactly equally near the float: zmij takes
//! the even one, `Display` the one further from zero. Such a tie needs a float whose exact value
//! ends one digit beyond its shortest form, i.e. a mantissa ending in dozens of zero bits (random
//! bit patterns show it in about 2 of 10⁴ values, mostly above 10¹⁰); computed times, angles,
//! quaternions and σ do not, and either text reads back to the same bits and is as short.

use std::io::Write;

/// Writes `v` to `w` as `write!(w, "{v}")` would (see the module's note on ties).
pub fn write_f64<W: Write + ?Sized>(w: &mut W, v: f64) -> std::io::Result<()> {
    if v.is_finite() {
        let mut digits = zmij::Buffer::new();
        let text = digits.format_finite(v).as_bytes();
        // zmij's plain form (|v| from 1e-5 to 1e16) is Display's but for the `.0` of whole
        // numbers; its exponent form is left to Display itself (rare in an attitude row).
        if is_plain(v, text) {
            return w.write_all(text.strip_suffix(b".0").unwrap_or(text));
        }
    }
    write!(w, "{v}")
}

/// Whether zmij's `text` of `v` is its plain form, not its exponent form. Well inside the plain
/// range by magnitude it is, whatever the digits; near the range's ends only an exponent's
/// `e` tells, and it sits within the last five bytes (`e-324` is the longest exponent). Both
/// spare a scan of the whole text (`contains`: 4 % of the offline tool's time).
fn is_plain(v: f64, text: &[u8]) -> bool {
    let magnitude = v.abs();
    (2e-5..5e15).contains(&magnitude)
        || magnitude == 0.0
        || !text[text.len().saturating_sub(5)..].contains(&b'e')
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    fn text(v: f64) -> String {
        let mut out = Vec::new();
        write_f64(&mut out, v).unwrap();
        String::from_utf8(out).unwrap()
    }

    #[test]
    fn is_display_on_the_edge_cases() {
        for v in [
            0.0,
            -0.0,
            1.0,
            -1.0,
            10.0,
            100.0,
            0.1,
            0.25,
            1e-5,
            1e-6,
            1e-7,
            1.5e-7,
            123456.0,
            1e15,
            1e16,
            1.2345678901234568e20,
            1e21,
            1e22,
            f64::MAX,
            f64::MIN_POSITIVE,
            5e-324,
            -5e-324,
            f64::EPSILON,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            60.0 - 4.0 * f64::EPSILON,
        ] {
            assert_eq!(text(v), format!("{v}"), "{v:e}");
        }
    }

    #[test]
    fn is_display_on_values_an_attitude_row_holds() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        for _ in 0..300_000 {
            let angle = rng.gen_range(-180.0..180.0);
            let quaternion = rng.gen_range(-1.0..1.0);
            let time = rng.gen_range(0.0..1e7);
            let sigma = rng.gen_range(0.0..1.0) * 10f64.powi(rng.gen_range(-12..3));
            for v in [angle, quaternion, time, sigma] {
                assert_eq!(text(v), format!("{v}"), "{v:e}");
            }
        }
    }

    /// Over all floats: the same bits read back, in as many characters as `Display` takes
    /// (both shortest); the text itself differs only at exact ties.
    #[test]
    fn reads_back_to_the_same_bits_on_random_bit_patterns() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(12);
        for _ in 0..300_000 {
            let v = f64::from_bits(rng.gen());
            if !v.is_finite() {
                continue;
            }
            let (t, d) = (text(v), format!("{v}"));
            assert_eq!(
                t.parse::<f64>().unwrap().to_bits(),
                v.to_bits(),
                "{v:e}: {t}"
            );
            assert_eq!(t.len(), d.len(), "{v:e}: {t} vs {d}");
        }
    }
}
