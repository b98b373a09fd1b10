//! Value parsers for the loops' command lines: a number of seconds or milliseconds, refused by
//! clap itself (naming the option) when it is not positive, not finite or above its bound.

/// A number that is not a positive, finite value within its bound.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum OutOfRange {
    /// Any positive number was allowed.
    #[error("expected a number above 0")]
    NotPositive,
    /// At most this.
    #[error("expected a number above 0 and at most {0}")]
    Above(f64),
}

/// A positive, finite number (`--duration`).
pub fn positive(s: &str) -> Result<f64, OutOfRange> {
    match s.trim().parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        _ => Err(OutOfRange::NotPositive),
    }
}

/// A positive number no greater than `max` (`--command-timeout-ms`, at most 50).
pub fn positive_at_most(
    max: f64,
) -> impl Fn(&str) -> Result<f64, OutOfRange> + Clone + Send + Sync + 'static {
    move |s| match positive(s) {
        Ok(v) if v <= max => Ok(v),
        _ => Err(OutOfRange::Above(max)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_positive_finite_numbers_within_the_bound_pass() {
        assert_eq!(positive("2.5"), Ok(2.5));
        for bad in ["0", "-1", "NaN", "inf", "ten", ""] {
            assert_eq!(positive(bad), Err(OutOfRange::NotPositive), "{bad}");
        }
        let ms = positive_at_most(50.0);
        assert_eq!(ms("50"), Ok(50.0));
        assert_eq!(ms("50.5"), Err(OutOfRange::Above(50.0)));
        assert_eq!(ms("0").unwrap_err().to_string(), "expected a number above 0 and at most 50");
    }
}
