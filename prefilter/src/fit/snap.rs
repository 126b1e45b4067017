//! Snapping fitted modes to the pure ones.
//!
//! A fit leaves many modes a hair from 0 or 1, where the loss hardly cares, yet a marcher
//! steps a pure mode (linear or exponential) without the inverse kernel's general case. Moving
//! those modes onto 0 and 1 trades a little held-out loss for cheaper marching; the fit
//! reports the loss on both sides of that trade.

/// Sets every mode within `eps` of 0 to 0, then every other mode within `eps` of 1 to 1, and
/// returns how many modes changed. A NaN `eps` changes nothing; the range callers accept is
/// `[0, 0.5]`, where the two bands do not overlap.
///
/// ```
/// use nonexp_prefilter::fit::snap::snap_modes;
/// let mut gamma = [0.0, 0.004, 0.3, 0.995, 1.0];
/// assert_eq!(snap_modes(&mut gamma, 0.01), 2);
/// assert_eq!(gamma, [0.0, 0.0, 0.3, 1.0, 1.0]);
/// ```
pub fn snap_modes(gamma: &mut [f64], eps: f64) -> usize {
    let mut changed = 0;
    for g in gamma.iter_mut() {
        let pure = if *g <= eps {
            0.0
        } else if *g >= 1.0 - eps {
            1.0
        } else {
            continue;
        };
        if *g != pure {
            *g = pure;
            changed += 1;
        }
    }
    changed
}

/// The share of modes that are exactly 0 or 1.
#[must_use]
pub fn pure_share(gamma: &[f64]) -> f64 {
    let pure = gamma.iter().filter(|&&g| g == 0.0 || g == 1.0).count();
    pure as f64 / gamma.len().max(1) as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zero_eps_changes_nothing_and_half_leaves_only_pure_modes() {
        let original = [0.0, 1e-12, 0.25, 0.5, 0.75, 1.0 - 1e-12, 1.0];
        let mut g = original;
        assert_eq!(snap_modes(&mut g, 0.0), 0);
        assert_eq!(g, original);
        assert_eq!(snap_modes(&mut g, 0.5), 5);
        assert_eq!(g, [0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 1.0]);
        assert!((pure_share(&g) - 1.0).abs() < 1e-15);
    }

    #[test]
    fn modes_outside_the_bands_stay_and_nan_eps_changes_nothing() {
        let mut g = [0.02, 0.5, 0.98];
        assert_eq!(snap_modes(&mut g, 0.01), 0);
        assert_eq!(g, [0.02, 0.5, 0.98]);
        assert_eq!(snap_modes(&mut g, f64::NAN), 0);
        assert_eq!(snap_modes(&mut g, 0.05), 2);
        assert_eq!(g, [0.0, 0.5, 1.0]);
        assert!((pure_share(&g) - 2.0 / 3.0).abs() < 1e-15);
    }
}
