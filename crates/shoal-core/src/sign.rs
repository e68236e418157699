//! Sign functions of the paper's notation section, with sgn(0) = 0 (docs/paper.md §3: it matters at
//! t = 0, where several sums are exactly zero).

use crate::lane::{Lane, Vec5Of};

/// sgn(x) with sgn(0) = 0 (and sgn(NaN) = NaN, so a NaN is never silently turned into a number).
#[inline]
pub fn sgn(x: f64) -> f64 {
    // Written so that the sign itself is a data dependency (copysign), not a branch: the
    // super-twisting observer's argument chatters around zero, and a sign-dependent branch
    // mispredicts about every other step. The remaining test is almost never taken.
    let unit = 1.0f64.copysign(x);
    if x == 0.0 || x.is_nan() {
        x // 0.0, -0.0 or NaN
    } else {
        unit
    }
}

/// Componentwise sgn (of one follower's 5-vector or of a lane set's).
#[inline]
pub fn sgn_vec<T: Lane>(v: &Vec5Of<T>) -> Vec5Of<T> {
    v.map(T::sgn)
}

/// sig^{1/2}(g)_j = |g_j|^{1/2} sgn(g_j), componentwise (notation of Section 1, used in eq. 26).
#[inline]
pub fn sig_half<T: Lane>(v: &Vec5Of<T>) -> Vec5Of<T> {
    v.map(|x| x.abs().sqrt() * x.sgn())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Vec5;

    #[test]
    fn sgn_of_zero_is_zero_and_nan_propagates() {
        assert_eq!(sgn(0.0), 0.0);
        assert_eq!(sgn(-0.0), 0.0);
        assert_eq!(sgn(2.5), 1.0);
        assert_eq!(sgn(-1e-300), -1.0);
        assert!(sgn(f64::NAN).is_nan());
    }

    #[test]
    fn sig_half_is_odd_and_squares_back() {
        let g = Vec5::new(4.0, -9.0, 0.0, 0.25, -2.0);
        let s = sig_half(&g);
        for j in 0..5 {
            assert!((s[j] * s[j].abs() - g[j]).abs() < 1e-12);
        }
        assert_eq!(sig_half(&-g), -s);
    }
}
