//! Adam with a projection: after each step a parameter is clamped back into its box, which is
//! how the fit keeps `gamma` in `[0, 1]` and the optical depth in a finite range.

/// First and second moment estimates of one parameter vector.
#[derive(Clone, Debug)]
pub struct Adam {
    m: Vec<f64>,
    v: Vec<f64>,
    steps: i32,
}

/// Decay of the first-moment (mean gradient) estimate per step: Kingma and Ba's default.
pub const BETA1: f64 = 0.9;
/// Decay of the second-moment (mean squared gradient) estimate per step: Kingma and Ba's
/// default.
pub const BETA2: f64 = 0.999;
/// Added to the root of the second moment so a parameter whose gradient has always been zero
/// takes a zero step rather than 0/0.
pub const EPSILON: f64 = 1e-8;

impl Adam {
    /// Moments for `len` parameters, all zero: the first steps are bias-corrected, so they
    /// are not damped by this start.
    pub fn new(len: usize) -> Adam {
        Adam { m: vec![0.0; len], v: vec![0.0; len], steps: 0 }
    }

    /// One step of size `lr` against `grad`, then clamps into `[lo, hi]`.
    pub fn step(&mut self, params: &mut [f64], grad: &[f64], lr: f64, lo: f64, hi: f64) {
        self.steps = self.steps.saturating_add(1);
        let c1 = 1.0 - BETA1.powi(self.steps);
        let c2 = 1.0 - BETA2.powi(self.steps);
        for ((p, g), (m, v)) in
            params.iter_mut().zip(grad).zip(self.m.iter_mut().zip(self.v.iter_mut()))
        {
            *m = BETA1 * *m + (1.0 - BETA1) * g;
            *v = BETA2 * *v + (1.0 - BETA2) * g * g;
            let update = lr * (*m / c1) / ((*v / c2).sqrt() + EPSILON);
            *p = (*p - update).clamp(lo, hi);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn minimises_a_quadratic_and_respects_the_box() {
        // f(x) = (x0 - 3)^2 + (x1 + 2)^2 in the box [-1, 1]^2: optimum (1, -1) on the boundary.
        let mut x = vec![0.0, 0.0];
        let mut adam = Adam::new(2);
        for i in 0..2000 {
            let grad = [2.0 * (x[0] - 3.0), 2.0 * (x[1] + 2.0)];
            adam.step(&mut x, &grad, 0.05 / (1.0 + f64::from(i) / 100.0), -1.0, 1.0);
            assert!(x.iter().all(|c| (-1.0..=1.0).contains(c)));
        }
        assert!((x[0] - 1.0).abs() < 1e-9 && (x[1] + 1.0).abs() < 1e-9, "{x:?}");
        // Unconstrained: reaches the interior optimum.
        let mut y = vec![0.0];
        let mut adam = Adam::new(1);
        for i in 0..5000 {
            let g = [2.0 * (y[0] - 0.3)];
            adam.step(&mut y, &g, 0.05 / (1.0 + f64::from(i) / 50.0), -10.0, 10.0);
        }
        assert!((y[0] - 0.3).abs() < 1e-3, "{y:?}");
    }

    #[test]
    fn first_step_moves_by_the_learning_rate_whatever_the_gradient_scale() {
        for scale in [1e-3, 1.0, 1e3] {
            let mut x = vec![0.0];
            Adam::new(1).step(&mut x, &[scale], 0.5, -9.0, 9.0);
            assert!((x[0] + 0.5).abs() < 1e-4, "{scale}: {x:?}");
        }
    }
}
