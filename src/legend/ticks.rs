//! Round values for the legend's sample spots and colour bars: multiples of one step of
//! 1, 2 or 5 times a power of ten, each written with the fewest decimals that give it
//! back, so a reader sees `0 10 20` and never `0.30000001` or a data percentile.

/// The multiples of the largest 1-2-5 step that gives at least `fewest` values in
/// `lo..=hi` (data units), ascending, with that step; `None` for an empty, reversed or
/// non-finite range.
pub fn round_ticks(lo: f64, hi: f64, fewest: usize) -> Option<(Vec<f64>, f64)> {
    if !(lo.is_finite() && hi.is_finite() && lo < hi) {
        return None;
    }
    let span = hi - lo;
    let top = span.log10().floor() as i32 + 1;
    for power in (top - 6..=top).rev() {
        for m in [5.0, 2.0, 1.0] {
            let step = m * 10f64.powi(power);
            // a hair of slack so an end that is a multiple is counted despite rounding
            let slack = 1e-9 * step;
            let (first, last) = (((lo - slack) / step).ceil(), ((hi + slack) / step).floor());
            let count = last - first + 1.0;
            if count >= fewest as f64 && count <= 1e4 {
                let ticks = (first as i64..=last as i64)
                    .map(|k| clean(k as f64 * step, step))
                    .collect();
                return Some((ticks, step));
            }
        }
    }
    None
}

/// `v` written with the step's decimals and read back (`3 * 0.1` is `0.3` again), and
/// `-0` as `0`.
fn clean(v: f64, step: f64) -> f64 {
    let decimals = (-step.log10().floor()).max(0.0) as usize;
    let r: f64 = format!("{v:.decimals$}").parse().unwrap_or(v);
    if r == 0.0 {
        0.0
    } else {
        r
    }
}

/// Three values for sample spots over `lo..=hi`: the lowest and highest of its round
/// ticks at a step that gives at least five, and between them the round value nearest
/// their middle at the coarsest step (`0 0.5 1`, `-800 0 800`); the range's own ends
/// where it has no round ticks (a constant layer: its one value).
pub fn sample_ticks(lo: f64, hi: f64) -> Vec<f64> {
    let Some((fine, _)) = round_ticks(lo, hi, 5) else {
        return if lo == hi || !hi.is_finite() {
            vec![lo]
        } else {
            vec![lo, 0.5 * (lo + hi), hi]
        };
    };
    let (a, b) = (fine[0], fine[fine.len() - 1]);
    let mid = 0.5 * (a + b);
    let middle = round_ticks(a, b, 3)
        .and_then(|(coarse, _)| {
            coarse
                .into_iter()
                .min_by(|x, y| (x - mid).abs().total_cmp(&(y - mid).abs()))
        })
        .unwrap_or(mid);
    vec![a, middle, b]
}

/// `v` with the fewest decimals that read back as it ([`crate::numbers::shortest`]).
pub fn tick_label(v: f64) -> String {
    crate::numbers::shortest(v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_round_steps_inside_the_range() {
        let (t, step) = round_ticks(3.7, 57.2, 3).unwrap();
        assert_eq!((t, step), (vec![10.0, 20.0, 30.0, 40.0, 50.0], 10.0));
        let (t, step) = round_ticks(0.0, 1.0, 3).unwrap();
        assert_eq!((t, step), (vec![0.0, 0.5, 1.0], 0.5));
        // a symmetric range keeps 0 in the middle
        assert_eq!(sample_ticks(-918.3, 918.3), vec![-800.0, 0.0, 800.0]);
        assert_eq!(sample_ticks(94.2, 195.7), vec![100.0, 140.0, 180.0]);
        assert_eq!(sample_ticks(0.013, 0.049), vec![0.015, 0.03, 0.045]);
        assert_eq!(sample_ticks(0.0, 1.0), vec![0.0, 0.5, 1.0]);
        // every label has at most 3 significant digits on these ranges, and no float noise
        for (lo, hi) in [
            (0.013, 0.049),
            (-1.0, 1.0),
            (94.2, 195.7),
            (1.0e-4, 7.3e-4),
            (2.0, 3017.0),
        ] {
            for v in sample_ticks(lo, hi) {
                let label = tick_label(v);
                let digits = label.trim_start_matches(['-', '0', '.']).replace('.', "");
                let digits = digits.trim_end_matches('0');
                assert!(digits.len() <= 3, "{lo}..{hi}: {label}");
                assert!(v >= lo - 1e-12 && v <= hi + 1e-12, "{v} outside {lo}..{hi}");
            }
        }
        assert_eq!(tick_label(3.0 * 0.1), "0.3");
        assert_eq!(tick_label(-0.0), "0");
        assert_eq!(sample_ticks(5.0, 5.0), vec![5.0]);
        assert_eq!(round_ticks(1.0, f64::NAN, 3), None);
    }
}
