//! A grid as a participating medium: its box, its extinction along a ray, free flights through
//! it and its albedo.
//!
//! Rays are marched from where they enter the grid's box to where they leave it, so the segment
//! handed to the marcher starts at the box (far camera positions cost no precision) and every
//! free-flight distance is measured from that entry point.

use nonexp_grid::{ChannelData, ChannelKind, SparseGrid};
use nonexp_simd::counters::Counter;
use nonexp_simd::march::{sample_counted, transmittance_counted, MarchOptions};
use nonexp_simd::Segment;

/// The albedo of a grid that stores none: Mitsuba 3's default for a `heterogeneous` medium.
pub const DEFAULT_ALBEDO: [f32; 3] = [0.75; 3];

/// A grid seen as a medium.
#[derive(Clone, Debug)]
pub struct GridMedium<'g> {
    grid: &'g SparseGrid,
    albedo: [Option<&'g ChannelData>; 3],
    constant_albedo: [f32; 3],
    options: MarchOptions,
}

/// What a free flight from a point did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Flight {
    /// It left the grid.
    Escaped,
    /// It scattered at `point`, in voxel `voxel`.
    Scattered { point: [f64; 3], voxel: [u32; 3] },
}

fn add(a: [f64; 3], b: [f64; 3], t: f64) -> [f64; 3] {
    [a[0] + t * b[0], a[1] + t * b[1], a[2] + t * b[2]]
}

impl<'g> GridMedium<'g> {
    /// The grid with its own albedo channels ([`DEFAULT_ALBEDO`] where it has none), the exact
    /// DDA and the non-exponential model.
    #[must_use]
    pub fn new(grid: &'g SparseGrid) -> Self {
        let channel = |kind| grid.extra_channels().iter().find(|(k, _)| *k == kind).map(|(_, c)| c);
        GridMedium {
            grid,
            albedo: [
                channel(ChannelKind::AlbedoR),
                channel(ChannelKind::AlbedoG),
                channel(ChannelKind::AlbedoB),
            ],
            constant_albedo: DEFAULT_ALBEDO,
            options: MarchOptions::exact(),
        }
    }

    /// The same medium with one albedo everywhere, instead of the grid's.
    #[must_use]
    pub fn with_albedo(mut self, albedo: [f32; 3]) -> Self {
        self.albedo = [None; 3];
        self.constant_albedo = albedo;
        self
    }

    /// The same medium marched with `options` (fixed steps, Beer-Lambert); batch settings do
    /// not matter here.
    #[must_use]
    pub fn with_options(mut self, options: MarchOptions) -> Self {
        self.options = options;
        self
    }

    #[must_use]
    pub fn grid(&self) -> &'g SparseGrid {
        self.grid
    }

    /// The grid's box, `(min, max)`.
    #[must_use]
    pub fn bounds(&self) -> ([f64; 3], [f64; 3]) {
        let o = self.grid.origin().map(f64::from);
        let edge = f64::from(self.grid.resolution()) * f64::from(self.grid.voxel_size());
        (o, o.map(|c| c + edge))
    }

    /// World size of a voxel.
    #[must_use]
    pub fn voxel_size(&self) -> f64 {
        f64::from(self.grid.voxel_size())
    }

    /// Where the ray `origin + t dir` (unit `dir`, `t >= 0`) is inside the box: `(t0, t1)`
    /// with `t0 < t1`, or `None`.
    #[must_use]
    pub fn clip(&self, origin: [f64; 3], dir: [f64; 3]) -> Option<(f64, f64)> {
        let (lo, hi) = self.bounds();
        let (mut t0, mut t1) = (0.0f64, f64::INFINITY);
        for a in 0..3 {
            if dir[a] == 0.0 {
                if origin[a] < lo[a] || origin[a] > hi[a] {
                    return None;
                }
                continue;
            }
            let inv = 1.0 / dir[a];
            let (mut near, mut far) = ((lo[a] - origin[a]) * inv, (hi[a] - origin[a]) * inv);
            if near > far {
                core::mem::swap(&mut near, &mut far);
            }
            t0 = t0.max(near);
            t1 = t1.min(far);
        }
        (t0 < t1 && t1.is_finite()).then_some((t0, t1))
    }

    /// The part of the ray inside the box as a segment, and the distance along the ray where
    /// it starts.
    fn segment(&self, origin: [f64; 3], dir: [f64; 3]) -> Option<(Segment, f64)> {
        let (t0, t1) = self.clip(origin, dir)?;
        let to32 = |p: [f64; 3]| p.map(|c| c as f32);
        Some((Segment::new(to32(add(origin, dir, t0)), to32(add(origin, dir, t1))), t0))
    }

    /// The transmittance from `origin` along unit `dir` out of the grid.
    pub fn transmittance<C: Counter>(
        &self,
        origin: [f64; 3],
        dir: [f64; 3],
        counter: &mut C,
    ) -> f32 {
        match self.segment(origin, dir) {
            Some((seg, _)) => transmittance_counted(self.grid, &seg, &self.options, counter),
            None => 1.0,
        }
    }

    /// A free flight from `origin` along unit `dir` with uniform random `u` in `(0, 1)`: where
    /// the transmittance falls to `u`, or escape. Its pdf is the model's `-dT/dt`, which
    /// cancels against the medium's scattering coefficient times `T` in the estimator (the
    /// extinction is monochromatic), leaving the albedo as the path's weight.
    pub fn fly<C: Counter>(
        &self,
        origin: [f64; 3],
        dir: [f64; 3],
        u: f32,
        counter: &mut C,
    ) -> Flight {
        let Some((seg, start)) = self.segment(origin, dir) else { return Flight::Escaped };
        match sample_counted(self.grid, &seg, u, &self.options, counter) {
            Some(f) => Flight::Scattered {
                point: add(origin, dir, start + f64::from(f.distance)),
                voxel: f.voxel,
            },
            None => Flight::Escaped,
        }
    }

    /// The albedo in `voxel`.
    #[must_use]
    pub fn albedo(&self, voxel: [u32; 3]) -> [f32; 3] {
        let slot = self.grid.slot(voxel[0], voxel[1], voxel[2]);
        core::array::from_fn(|c| match (self.albedo[c], slot) {
            (Some(channel), Some(slot)) => channel.at(slot),
            _ => self.constant_albedo[c],
        })
    }
}
