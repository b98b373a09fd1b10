//! The elementary functions that `core` lacks, from `libm`: the same bits on every target,
//! so that a microcontroller, a C host and the offline simulator agree to the last digit.

pub(crate) fn sin_cos(x: f64) -> (f64, f64) {
    libm::sincos(x)
}

pub(crate) fn exp(x: f64) -> f64 {
    libm::exp(x)
}
