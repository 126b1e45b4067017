//! The straight pieces of rays that every marcher takes, and the random sets of them that
//! `nonexp bench`, the charts and the tests march.

use nonexp_core::rng::SplitMix64;

/// A segment in world space from `start` to `end`. Its parameter is world distance from
/// `start`: the traversal's entry and exit values, free-flight distances and step lengths are
/// all in world units along it.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Segment {
    /// Where the segment starts (world units): distance 0 of its parameter.
    pub start: [f32; 3],
    /// Where it ends (world units), at distance [`length`](Self::length) from `start`.
    pub end: [f32; 3],
}

impl Segment {
    /// The segment from `start` to `end`, unchecked: non-finite endpoints and zero lengths are
    /// the marchers' to answer (transmittance NaN and 1, see [`march`](crate::march)).
    #[must_use]
    pub const fn new(start: [f32; 3], end: [f32; 3]) -> Self {
        Segment { start, end }
    }

    /// `end - start`.
    #[must_use]
    pub fn delta(&self) -> [f32; 3] {
        [self.end[0] - self.start[0], self.end[1] - self.start[1], self.end[2] - self.start[2]]
    }

    /// World length.
    #[must_use]
    pub fn length(&self) -> f32 {
        let d = self.delta();
        (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
    }

    /// The unit direction, `None` for zero or non-finite length.
    #[must_use]
    pub fn direction(&self) -> Option<[f32; 3]> {
        let d = self.delta();
        let len = self.length();
        (len > 0.0 && len.is_finite()).then(|| d.map(|c| c / len))
    }

    /// Both endpoints finite.
    #[must_use]
    pub fn is_finite(&self) -> bool {
        self.start.iter().chain(&self.end).all(|c| c.is_finite())
    }

    /// The part of the segment inside the box `[lo, hi]` (world units), with the world distance
    /// from `start` to the part's start. Computed in `f64`: by slabs while the endpoints are
    /// within `2^20` box sizes of the world origin, beyond that from the line's moment
    /// `start x end`, whose products of `f32` values are exact, so the part is within `f64`
    /// rounding of the exact one however far the endpoints are (up to `f32::MAX`): the marchers
    /// then work in `f32` with coordinates of the size of the box, not of the endpoints. An
    /// endpoint inside the box is kept bit for bit.
    ///
    /// ```
    /// use nonexp_simd::segment::{Clip, Segment};
    /// let far = Segment::new([-1.0e30, 0.5, 0.5], [1.0e30, 0.5, 0.5]);
    /// let Clip::Inside { segment, offset } = far.clip_to_box([0.0; 3], [1.0; 3]) else {
    ///     panic!("the segment crosses the box")
    /// };
    /// assert_eq!(segment, Segment::new([0.0, 0.5, 0.5], [1.0, 0.5, 0.5]));
    /// assert_eq!(offset, 1.0e30_f32 as f64);
    /// let away = Segment::new([2.0, 0.5, 0.5], [3.0, 0.5, 0.5]);
    /// assert_eq!(away.clip_to_box([0.0; 3], [1.0; 3]), Clip::Outside);
    /// let nan = Segment::new([f32::NAN, 0.5, 0.5], [3.0, 0.5, 0.5]);
    /// assert_eq!(nan.clip_to_box([0.0; 3], [1.0; 3]), Clip::Invalid);
    /// ```
    #[must_use]
    pub fn clip_to_box(&self, lo: [f64; 3], hi: [f64; 3]) -> Clip {
        if !self.is_finite() {
            return Clip::Invalid;
        }
        let (p0, p1) = (self.start.map(f64::from), self.end.map(f64::from));
        let inside = |p: &[f64; 3]| (0..3).all(|a| p[a] >= lo[a] && p[a] <= hi[a]);
        let (keep0, keep1) = (inside(&p0), inside(&p1));
        if keep0 && keep1 {
            return Clip::Inside { segment: *self, offset: 0.0 };
        }
        let d = [p1[0] - p0[0], p1[1] - p0[1], p1[2] - p0[2]];
        let reach = p0.iter().chain(&p1).fold(0.0f64, |m, c| m.max(c.abs()));
        let size = lo.iter().chain(&hi).fold(0.0f64, |m, c| m.max(c.abs()));
        if reach <= SLAB_REACH * size {
            return self.clip_by_slabs(p0, d, lo, hi, (keep0, keep1));
        }
        let dd = dot(d, d);
        if dd == 0.0 {
            return Clip::Outside;
        }
        let u = d.map(|c| c / dd.sqrt());
        // The point of the line nearest the world origin, `(d x m) / |d|^2` with the moment
        // `m = p0 x p1`: `p0 - (p0 . u) u` would cancel to nothing for far endpoints.
        let q = cross(d, cross(p0, p1)).map(|c| c / dd);
        let (s_start, s_end) = (dot(p0, u), dot(p1, u));
        let (mut t0, mut t1) = (s_start, s_end);
        for a in 0..3 {
            if u[a] != 0.0 {
                let (ta, tb) = ((lo[a] - q[a]) / u[a], (hi[a] - q[a]) / u[a]);
                t0 = t0.max(ta.min(tb));
                t1 = t1.min(ta.max(tb));
            } else if !(q[a] >= lo[a] && q[a] <= hi[a]) {
                return Clip::Outside;
            }
        }
        if t0 >= t1 {
            return Clip::Outside;
        }
        let at = |t: f64| [0, 1, 2].map(|a| (q[a] + u[a] * t) as f32);
        let start = if keep0 { self.start } else { at(t0) };
        let end = if keep1 { self.end } else { at(t1) };
        let offset = if keep0 { 0.0 } else { (t0 - s_start).max(0.0) };
        Clip::Inside { segment: Segment { start, end }, offset }
    }

    /// [`Segment::clip_to_box`] by slabs along `start + t d`, `t` in `[0, 1]`: three divisions
    /// instead of twelve. The entry point `start + t d` loses `|start| 2^-53` to cancellation,
    /// harmless while `start` is within [`SLAB_REACH`] box sizes of the world origin.
    fn clip_by_slabs(
        &self,
        p0: [f64; 3],
        d: [f64; 3],
        lo: [f64; 3],
        hi: [f64; 3],
        (keep0, keep1): (bool, bool),
    ) -> Clip {
        let (mut t0, mut t1) = (0.0f64, 1.0f64);
        for a in 0..3 {
            if d[a] != 0.0 {
                let inv = 1.0 / d[a];
                let (ta, tb) = ((lo[a] - p0[a]) * inv, (hi[a] - p0[a]) * inv);
                t0 = t0.max(ta.min(tb));
                t1 = t1.min(ta.max(tb));
            } else if !(p0[a] >= lo[a] && p0[a] <= hi[a]) {
                return Clip::Outside;
            }
        }
        if t0 >= t1 {
            return Clip::Outside;
        }
        let at = |t: f64| [0, 1, 2].map(|a| d[a].mul_add(t, p0[a]) as f32);
        let start = if keep0 { self.start } else { at(t0) };
        let end = if keep1 { self.end } else { at(t1) };
        let offset = if keep0 { 0.0 } else { t0 * dot(d, d).sqrt() };
        Clip::Inside { segment: Segment { start, end }, offset }
    }

    /// `[x0, y0, z0, x1, y1, z1]`, the order of the CSV files and the OpenVDB peer.
    #[must_use]
    pub const fn to_array(&self) -> [f32; 6] {
        let (a, b) = (self.start, self.end);
        [a[0], a[1], a[2], b[0], b[1], b[2]]
    }
}

/// Where a segment meets a box ([`Segment::clip_to_box`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Clip {
    /// The part of the segment inside the box, and the world distance from the original start
    /// to the part's start (0 when the start is inside).
    Inside {
        /// The part inside the box; an endpoint of the original that is inside is kept bit
        /// for bit.
        segment: Segment,
        /// World distance from the original `start` to `segment.start`: add it to distances
        /// along `segment` to measure them from the original start.
        offset: f64,
    },
    /// The segment misses the box, only touches it, or has zero length outside it.
    Outside,
    /// An endpoint is not finite.
    Invalid,
}

/// Endpoints within this many box sizes of the world origin are clipped by slabs
/// ([`Segment::clip_to_box`]): their cancellation error, at most `2^20 2^-53 = 2^-33` box
/// sizes, stays far below the `2^-24` of rounding the clipped endpoints to `f32`.
const SLAB_REACH: f64 = 1_048_576.0;

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

impl From<[f32; 6]> for Segment {
    fn from(c: [f32; 6]) -> Self {
        Segment { start: [c[0], c[1], c[2]], end: [c[3], c[4], c[5]] }
    }
}

impl From<Segment> for [f32; 6] {
    fn from(s: Segment) -> Self {
        s.to_array()
    }
}

/// `count` segments with both endpoints uniform in `[-0.3, 1.3]^3` (the OpenVDB peer's random
/// segments), from `seed`: incoherent rays, many of them partly or wholly outside the unit cube.
#[must_use]
pub fn random_segments(count: usize, seed: u64) -> Vec<Segment> {
    let mut rng = SplitMix64::new(seed);
    (0..count)
        .map(|_| {
            Segment::from(core::array::from_fn::<f32, 6, _>(|_| rng.uniform(-0.3, 1.3) as f32))
        })
        .collect()
}
