//! Numbers as a person reads them in messages: compact whatever their size, lengths in a unit that shows their digits.

/// `x` in the fewest characters that read back to it: plain decimals between 1e-4 and 1e7,
/// scientific notation outside (so 1e300 is `1e300`, not three hundred digits).
pub fn number(x: f64) -> String {
    let a = x.abs();
    if x == 0.0 || !x.is_finite() || (1e-4..1e7).contains(&a) { format!("{x}") } else { format!("{x:e}") }
}

/// A length with four significant digits in m, mm or µm, whichever shows them (`0.000000 m`
/// says nothing about a depth of 3e-8 m).
pub fn length(m: f64) -> String {
    let a = m.abs();
    if !m.is_finite() {
        format!("{m} m")
    } else if a >= 1.0 {
        format!("{m:.4} m")
    } else if a >= 1e-3 {
        format!("{:.4} mm", m * 1e3)
    } else if a >= 1e-6 || a == 0.0 {
        format!("{:.4} µm", m * 1e6)
    } else {
        format!("{m:.3e} m")
    }
}

/// `v` to `decimals` places, a value that rounds to zero without a sign: a normal's zero
/// component, or a coordinate that does not move, comes out of round-off either side of zero,
/// and "-0.000" beside "0.000" would say a difference that is not there (captions, summaries).
pub fn fixed(v: f64, decimals: usize) -> String {
    let s = format!("{v:.decimals$}");
    if s.bytes().all(|b| matches!(b, b'-' | b'0' | b'.')) { s.trim_start_matches('-').to_string() } else { s }
}

/// [`fixed`] with its sign always written, zero as "+0…".
pub fn signed(v: f64, decimals: usize) -> String {
    let s = fixed(v, decimals);
    if s.starts_with('-') { s } else { format!("+{s}") }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_stay_short_and_exact() {
        for (x, want) in [(1e300, "1e300"), (-2.5e-9, "-2.5e-9"), (0.5, "0.5"), (1200.0, "1200"), (0.0, "0"), (f64::NAN, "NaN")] {
            assert_eq!(number(x), want);
        }
        for x in [1e300, 1.234567890123e-20, 0.1, 123456.789] {
            assert_eq!(number(x).parse::<f64>().unwrap(), x, "reads back");
        }
    }

    #[test]
    fn lengths_show_their_digits() {
        assert_eq!(length(2.0), "2.0000 m");
        assert_eq!(length(0.003), "3.0000 mm");
        assert_eq!(length(5e-6), "5.0000 µm");
        assert_eq!(length(3e-8), "3.000e-8 m");
        assert_eq!(length(4e-12), "4.000e-12 m");
    }
}
