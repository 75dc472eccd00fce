//! Rendering: human-readable text, the sheet as Markdown and CSV, SVG plots.
//! Nothing here computes physics; it only shows what the reductions found.

pub mod plot;
pub mod table;
pub mod text;

/// A number with `sig` significant digits, plain notation where readable.
pub(crate) fn sig(x: f64, sig: usize) -> String {
    if x == 0.0 || !x.is_finite() {
        return format!("{x}");
    }
    let mag = x.abs().log10().floor() as i32;
    if !(-4..6).contains(&mag) {
        return format!("{:.*e}", sig.saturating_sub(1), x);
    }
    let decimals = (sig as i32 - 1 - mag).max(0) as usize;
    format!("{x:.decimals$}")
}

/// `value [low, high]` with `sig` significant digits.
pub(crate) fn with_interval(value: f64, ci: Option<[f64; 2]>, digits: usize) -> String {
    match ci {
        Some([lo, hi]) => {
            // As many more digits as it takes for an interval that is not
            // zero-width to read as one (issue 29 item 6), at most six more.
            let digits = (digits..=digits + 6)
                .find(|&d| lo == hi || sig(lo, d) != sig(hi, d))
                .unwrap_or(digits + 6);
            format!(
                "{} [{}, {}]",
                sig(value, digits),
                sig(lo, digits),
                sig(hi, digits)
            )
        }
        None => format!("{} (no interval)", sig(value, digits)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn significant_digits() {
        assert_eq!(sig(0.0024216, 3), "0.00242");
        assert_eq!(sig(80.6, 3), "80.6");
        assert_eq!(sig(1.55e-5, 3), "1.55e-5");
        assert_eq!(with_interval(1.0, Some([0.5, 1.5]), 2), "1.0 [0.50, 1.5]");
        // A narrow interval gets the digits it needs to read as an interval.
        assert_eq!(
            with_interval(0.32002, Some([0.31984, 0.32021]), 3),
            "0.3200 [0.3198, 0.3202]"
        );
    }
}
