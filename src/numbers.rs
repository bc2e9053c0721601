//! Numbers as people read them: the fewest decimals that give a value back
//! ([`shortest`]), and a value rounded to significant digits ([`rounded`]) for messages
//! such as `-v`'s (`sigma 162.1 m`, not `162.07390202702703`).

/// `v` with the fewest decimals (up to 12) that read back as `v` to one part in 10^9:
/// `0.3`, `20`, `-1.25`, `1e-7` for values too small for that.
pub fn shortest(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return if v.is_finite() { "0".into() } else { format!("{v}") };
    }
    for decimals in 0..=12usize {
        let s = format!("{v:.decimals$}");
        let back: f64 = s.parse().unwrap_or(f64::NAN);
        if (back - v).abs() <= 1e-9 * v.abs() {
            return if s.starts_with('-') && back == 0.0 {
                "0".into()
            } else {
                s
            };
        }
    }
    format!("{v:e}")
}

/// `v` rounded to `digits` significant digits and written as [`shortest`] writes it
/// (no trailing zeros): 162.07390202702703 -> "162.1", 0.30000001192092896 -> "0.3";
/// magnitudes past 1e15 or under 1e-6 in exponent form.
pub fn rounded(v: f64, digits: usize) -> String {
    if v == 0.0 || !v.is_finite() {
        return shortest(v);
    }
    let scale = 10f64.powi(digits.max(1) as i32 - 1 - v.abs().log10().floor() as i32);
    let r = (v * scale).round() / scale;
    if r.abs() >= 1e15 || r.abs() < 1e-6 {
        return format!("{:.*e}", digits.max(1) - 1, v);
    }
    shortest(r)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_print_rounded_to_significant_digits() {
        assert_eq!(rounded(162.07390202702703, 4), "162.1");
        assert_eq!(rounded(0.30000001192092896, 4), "0.3");
        assert_eq!(rounded(-0.000123456, 3), "-0.000123");
        assert_eq!(rounded(450.0, 4), "450");
        assert_eq!(rounded(20.0534, 4), "20.05");
        assert_eq!(rounded(0.0, 4), "0");
        assert_eq!(rounded(1e300, 3), "1.00e300");
        assert_eq!(rounded(f64::NAN, 3), "NaN");
        assert_eq!(shortest(-1.25), "-1.25");
    }
}
