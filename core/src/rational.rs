//! Bivariate rational functions with fitted coefficients, evaluated in Horner form.

use crate::real::Real;

/// `P(d, g) / Q(d, g)`; row `i` of each table holds the coefficients of `d^i` as increasing
/// powers of `g`.
pub(crate) struct Rational {
    pub numerator: &'static [&'static [f64]],
    pub denominator: &'static [&'static [f64]],
}

impl Rational {
    #[inline(always)]
    pub(crate) fn eval<R: Real>(&self, d: R, g: R) -> R {
        horner2(self.numerator, d, g) / horner2(self.denominator, d, g)
    }
}

#[inline(always)]
fn horner2<R: Real>(rows: &[&[f64]], d: R, g: R) -> R {
    rows.iter().rev().fold(R::splat(0.0), |acc, row| {
        let in_g = row.iter().rev().fold(R::splat(0.0), |a, &c| a.mul_add(g, R::splat(c)));
        acc.mul_add(d, in_g)
    })
}
