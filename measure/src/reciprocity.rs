//! Reciprocity of the telescoping model across two adjacent voxels (the seed's Fig. 1).
//!
//! Voxel 0 has extinction `sigma_0` and mode `gamma_0`, voxel 1 `sigma_1` and `gamma_1`; both
//! are one unit long along the ray. `T(a->b)` enters voxel 0 with `T = 1` and telescopes through
//! voxel 0, then voxel 1; `T(b->a)` goes through voxel 1, then voxel 0. Each voxel is one f64
//! step of the core, `T' = f(f^-1(T, gamma_i) + sigma_i, gamma_i)`: exact for piecewise-constant
//! fields, so `|T(a->b) - T(b->a)|` is the model's own non-reciprocity, not a quadrature error.
//!
//! The difference vanishes when the modes are equal (both orders are `f(sigma_0 + sigma_1, g)`),
//! when either voxel is empty (a zero step changes nothing) and when the path is opaque.
//!
//! ```
//! use nonexp_measure::reciprocity::{both_ways, map, Options};
//! let (ab, ba) = both_ways([1.0, 2.0_f64.ln()], [0.0, 1.0]);
//! assert!(((ab - ba).abs() - 0.25).abs() < 1e-15); // the largest difference there is
//! let m = map([0.0, 1.0], &Options { samples: 5, sigma_max: 4.0 });
//! assert_eq!(m.cells.len(), 25);
//! assert_eq!(m.peak().sigma, [1.0, 1.0]);
//! ```

use nonexp_core::step::step;

/// The two `(gamma_0, gamma_1)` pairs of the seed's Fig. 1.
pub const FIG1_GAMMAS: [[f64; 2]; 2] = [[0.1, 0.5], [0.0, 1.0]];

/// The transmittance through voxels of unit length, in order, starting from `T = 1`; each
/// voxel is `(sigma, gamma)`.
#[must_use]
pub fn through(voxels: &[(f64, f64)]) -> f64 {
    voxels.iter().fold(1.0, |t, &(sigma, gamma)| step(t, sigma, gamma))
}

/// `(T(a->b), T(b->a))` across voxel 0 (`sigma[0]`, `gamma[0]`) and voxel 1.
#[must_use]
pub fn both_ways(sigma: [f64; 2], gamma: [f64; 2]) -> (f64, f64) {
    let (v0, v1) = ((sigma[0], gamma[0]), (sigma[1], gamma[1]));
    (through(&[v0, v1]), through(&[v1, v0]))
}

/// The grid the maps are sampled on.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Options {
    /// Samples per axis (at least 2), including both ends of `[0, sigma_max]`.
    pub samples: usize,
    /// The largest extinction on each axis.
    pub sigma_max: f64,
}

impl Default for Options {
    /// The seed's range `[0, 4]` at steps of 0.05.
    fn default() -> Self {
        Options { samples: 81, sigma_max: 4.0 }
    }
}

impl Options {
    /// The extinction of sample `i` on either axis.
    #[must_use]
    pub fn sigma(&self, i: usize) -> f64 {
        self.sigma_max * i as f64 / (self.samples.max(2) - 1) as f64
    }
}

/// Both directions at one `(sigma_0, sigma_1)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cell {
    /// `[sigma_0, sigma_1]`.
    pub sigma: [f64; 2],
    /// `T(a->b)`: voxel 0, then voxel 1.
    pub forward: f64,
    /// `T(b->a)`: voxel 1, then voxel 0.
    pub backward: f64,
}

impl Cell {
    /// `|T(a->b) - T(b->a)|`.
    #[must_use]
    pub fn abs_diff(&self) -> f64 {
        (self.forward - self.backward).abs()
    }
}

/// One gamma pair's map over the grid.
#[derive(Clone, Debug, PartialEq)]
pub struct Map {
    /// `[gamma_0, gamma_1]`.
    pub gamma: [f64; 2],
    /// The grid.
    pub options: Options,
    /// `samples^2` cells, rows of constant `sigma_1`: cell `(i0, i1)` is at `i1 * samples + i0`.
    pub cells: Vec<Cell>,
}

impl Map {
    /// The cell of largest `|dT|` (the first one on ties).
    #[must_use]
    pub fn peak(&self) -> Cell {
        let first = Cell { sigma: [0.0; 2], forward: 1.0, backward: 1.0 };
        self.cells.iter().copied().fold(first, |best, c| {
            if c.abs_diff() > best.abs_diff() {
                c
            } else {
                best
            }
        })
    }

    /// The mean `|dT|` over the grid's cells.
    #[must_use]
    pub fn mean(&self) -> f64 {
        let sum: f64 = self.cells.iter().map(Cell::abs_diff).sum();
        sum / self.cells.len().max(1) as f64
    }
}

/// Samples `|T(a->b) - T(b->a)|` for one gamma pair over `[0, sigma_max]^2`.
#[must_use]
pub fn map(gamma: [f64; 2], options: &Options) -> Map {
    let n = options.samples.max(2);
    let cells = (0..n * n)
        .map(|k| {
            let sigma = [options.sigma(k % n), options.sigma(k / n)];
            let (forward, backward) = both_ways(sigma, gamma);
            Cell { sigma, forward, backward }
        })
        .collect();
    Map { gamma, options: Options { samples: n, ..*options }, cells }
}

/// The maps of the seed's two gamma pairs ([`FIG1_GAMMAS`]).
#[must_use]
pub fn measure(options: &Options) -> Vec<Map> {
    FIG1_GAMMAS.iter().map(|&g| map(g, options)).collect()
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::panic)]
    use super::*;

    /// Equal modes: `f^-1(f(s0, g), g) = s0` wherever `f(s0, g) > 0`, so either order is
    /// `f(sigma_0 + sigma_1, g)`; where voxel 0 alone is opaque (`g = 0`, `s0 >= 2`) both are 0.
    /// Checked against the kernel formula itself, written out here.
    #[test]
    fn equal_modes_are_reciprocal() {
        let f = |tau: f64, g: f64| g * (-tau).exp() + (1.0 - g) * (1.0 - tau / 2.0).max(0.0);
        let options = Options { samples: 41, sigma_max: 4.0 };
        for g in [0.0, 0.1, 0.5, 0.9, 1.0] {
            let m = map([g, g], &options);
            for c in &m.cells {
                let want = f(c.sigma[0] + c.sigma[1], g);
                assert!(c.abs_diff() <= 1e-15, "g={g} {c:?}");
                assert!((c.forward - want).abs() <= 2e-15, "g={g} {c:?} want {want}");
            }
        }
    }

    /// An empty voxel changes nothing, whichever side it is on: the axes of every map are 0.
    #[test]
    fn empty_voxel_is_reciprocal() {
        for gamma in [[0.1, 0.5], [0.0, 1.0], [1.0, 0.0], [0.3, 0.8]] {
            for s in [0.0, 0.05, 0.7, 1.99, 2.0, 3.5] {
                for sigma in [[0.0, s], [s, 0.0]] {
                    let (ab, ba) = both_ways(sigma, gamma);
                    assert_eq!(ab, ba, "{gamma:?} {sigma:?}");
                }
            }
        }
    }

    /// Linear voxel 0 (`gamma_0 = 0`), exponential voxel 1 (`gamma_1 = 1`), by hand.
    ///
    /// a->b: voxel 0 gives `T1 = f(s0, 0) = max(0, 1 - s0/2)`. Voxel 1 maps it to the optical
    /// depth `f^-1(T1, 1) = -ln T1` and adds `s1`: `T = exp(ln T1 - s1) = T1 e^-s1`, so
    /// `T(a->b) = max(0, 1 - s0/2) e^-s1` (and 0 stays 0).
    ///
    /// b->a: voxel 1 gives `T1 = e^-s1`. Voxel 0 maps it to `f^-1(T1, 0) = 2 (1 - T1)` and adds
    /// `s0`: `T = max(0, 1 - (2 (1 - e^-s1) + s0)/2)`, so `T(b->a) = max(0, e^-s1 - s0/2)`.
    ///
    /// Where both are positive, `dT = (s0/2)(1 - e^-s1)`; where `e^-s1 <= s0/2 < 1` only a->b
    /// transmits, `dT = (1 - s0/2) e^-s1`; beyond `s0 = 2` both are 0. On the boundary
    /// `x = s0/2 = e^-s1` both read `x (1 - x)`, largest at `x = 1/2`: `dT = 1/4` at
    /// `(s0, s1) = (1, ln 2)`, the global maximum (each branch grows towards the boundary).
    #[test]
    fn linear_then_exponential_closed_form() {
        let points: [(f64, f64); 9] = [
            (0.5, 0.5),
            (1.0, 2f64.ln()),
            (1.0, 0.25),
            (1.5, 1.0),
            (0.2, 3.0),
            (1.9, 0.1),
            (2.0, 0.3),
            (3.0, 1.0),
            (0.05, 4.0),
        ];
        for (s0, s1) in points {
            let e1 = (-s1).exp();
            let ab_want = (1.0 - s0 / 2.0).max(0.0) * e1;
            let ba_want = (e1 - s0 / 2.0).max(0.0);
            let (ab, ba) = both_ways([s0, s1], [0.0, 1.0]);
            assert!((ab - ab_want).abs() <= 1e-16, "({s0}, {s1}): {ab} vs {ab_want}");
            assert!((ba - ba_want).abs() <= 1e-16, "({s0}, {s1}): {ba} vs {ba_want}");
            let dt_want = if s0 >= 2.0 {
                0.0
            } else if e1 >= s0 / 2.0 {
                s0 / 2.0 * (1.0 - e1)
            } else {
                (1.0 - s0 / 2.0) * e1
            };
            assert!(((ab - ba).abs() - dt_want).abs() <= 1e-16, "({s0}, {s1})");
        }
        let (ab, ba) = both_ways([1.0, 2f64.ln()], [0.0, 1.0]);
        assert!(((ab - ba) - 0.25).abs() <= 1e-15, "{ab} {ba}");
    }

    /// The map's peak and mean for (0, 1) on the default grid, from the closed forms above.
    #[test]
    fn linear_exponential_map_peak() {
        let m = map([0.0, 1.0], &Options::default());
        let p = m.peak();
        // On the 0.05 grid the largest of the two branches is at (1, 0.7), just past the
        // boundary (e^-0.7 = 0.4966 < 1/2): dT = (1 - 1/2) e^-0.7 = 0.2483; the runners-up
        // (0.95, 0.75) and (1.05, 0.65) give 0.2480.
        assert_eq!(p.sigma, [1.0, 0.7]);
        assert!((p.abs_diff() - 0.5 * (-0.7f64).exp()).abs() < 1e-16, "{p:?}");
        let n = m.options.samples;
        assert_eq!(m.cells.len(), n * n);
    }

    /// Golden values of `T(a->b)`, `T(b->a)` from an independent mpmath implementation (Lambert
    /// W closed form of the inverse, checked by bisection, 60 digits, rounded to f64), pasted
    /// from the output of `python3 tools/reciprocity_reference.py`. Relative error within 8 ulp.
    #[test]
    fn both_ways_match_mpmath() {
        for &(g0, g1, s0, s1, ab_want, ba_want) in GOLDEN {
            let (ab, ba) = both_ways([s0, s1], [g0, g1]);
            let tol = |want: f64| 8.0 * f64::EPSILON * want;
            let at = format!("gamma ({g0}, {g1}), sigma ({s0}, {s1})");
            assert!((ab - ab_want).abs() <= tol(ab_want), "{at}: {ab:e} vs {ab_want:e}");
            assert!((ba - ba_want).abs() <= tol(ba_want), "{at}: {ba:e} vs {ba_want:e}");
        }
    }

    #[rustfmt::skip]
    const GOLDEN: &[(f64, f64, f64, f64, f64, f64)] = &[
    // (gamma_0, gamma_1, sigma_0, sigma_1, T(a->b), T(b->a))
    (0.1, 0.5, 0.5, 0.5, 0.47866673769370655, 0.43195259004809994),
    (0.1, 0.5, 1.0, 2.0, 0.028030360864019485, 0.0055943077116137425),
    (0.1, 0.5, 2.0, 1.0, 0.004978706836786395, 0.004464565736821812),
    (0.1, 0.5, 0.25, 3.0, 0.020567338161924794, 0.010801324458363425),
    (0.1, 0.5, 3.0, 0.25, 0.003877420783172201, 0.0036034394682594568),
    (0.1, 0.5, 1.0, 4.0, 0.0037934968267565408, 0.0033689734995427335),
    (0.1, 0.5, 4.0, 4.0, 3.354626279025118e-05, 0.00016773131395125593),
    (0.1, 0.5, 1.5, 0.75, 0.05428227900813162, 0.009315591493554366),
    (0.1, 0.5, 4.0, 1.0, 0.0006737946999085467, 0.0006042132685212564),
    (0.1, 0.5, 0.05, 0.05, 0.9366223027444562, 0.9360558492650404),
    // (0.1, 0.5): largest |dT| of these points 0.0467141 at (0.5, 0.5)
    (0.0, 1.0, 0.5, 0.5, 0.45489799478447507, 0.3565306597126334),
    (0.0, 1.0, 1.0, 2.0, 0.06766764161830635, 0.0),
    (0.0, 1.0, 2.0, 1.0, 0.0, 0.0),
    (0.0, 1.0, 0.25, 3.0, 0.04356368482188095, 0.0),
    (0.0, 1.0, 3.0, 0.25, 0.0, 0.0),
    (0.0, 1.0, 1.0, 4.0, 0.00915781944436709, 0.0),
    (0.0, 1.0, 4.0, 4.0, 0.0, 0.0),
    (0.0, 1.0, 1.5, 0.75, 0.11809163818525367, 0.0),
    (0.0, 1.0, 4.0, 1.0, 0.0, 0.0),
    (0.0, 1.0, 0.05, 0.05, 0.9274486888881962, 0.926229424500714),
    // (0.0, 1.0): largest |dT| of these points 0.118092 at (1.5, 0.75)
    ];
}
