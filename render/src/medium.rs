//! A grid as a participating medium: its box, its extinction along a ray, free flights through
//! it, its albedo and its phase function.
//!
//! Rays are marched from where they enter the grid's box to where they leave it, so the segment
//! handed to the marcher starts at the box (far camera positions cost no precision) and every
//! free-flight distance is measured from that entry point.

use nonexp_grid::{ChannelData, ChannelKind, SparseGrid};
use nonexp_simd::counters::{Counter, Counts};
use nonexp_simd::march::{
    sample_counted, sample_many_counted, transmittance_counted, transmittance_many_counted,
    MarchOptions,
};
use nonexp_simd::Segment;

use crate::phase::Phase;
use crate::scene::{Event, Framing, Ray, Scene};

/// The albedo of a grid that stores none: Mitsuba 3's default for a `heterogeneous` medium.
pub const DEFAULT_ALBEDO: [f32; 3] = [0.75; 3];

/// A grid seen as a medium.
#[derive(Clone, Debug)]
pub struct GridMedium<'g> {
    grid: &'g SparseGrid,
    albedo: [Option<&'g ChannelData>; 3],
    constant_albedo: [f32; 3],
    options: MarchOptions,
    shadow_rays_reversed: bool,
    scatter_offset: f64,
    offset_along_direction: bool,
    framed: (([f64; 3], [f64; 3]), Framing),
    sggx: bool,
}

/// What a free flight from a point did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Flight {
    /// It left the grid.
    Escaped,
    /// It scattered.
    Scattered {
        /// Where, in world coordinates.
        point: [f64; 3],
        /// The grid coordinates of the voxel holding `point`, by which (with `point`, in a
        /// split voxel) its albedo and phase function are looked up.
        voxel: [u32; 3],
    },
}

/// The box a default camera frames for `grid`: the scene bounds it keeps (those of the mesh it
/// was voxelized from), so that the grid and its mesh are seen alike, else its occupied voxels.
#[must_use]
pub fn framed_box(grid: &SparseGrid) -> (([f64; 3], [f64; 3]), Framing) {
    match grid.scene_bounds() {
        Some(b) => ((b.lo.map(f64::from), b.hi.map(f64::from)), Framing::KeptSceneBounds),
        None => (occupied_bounds(grid), Framing::OccupiedVoxels),
    }
}

/// The box of the occupied voxels (the grid's box when none is): what there is to see.
fn occupied_bounds(grid: &SparseGrid) -> ([f64; 3], [f64; 3]) {
    let (mut lo, mut hi) = ([u32::MAX; 3], [0u32; 3]);
    for v in grid.occupied_coordinates() {
        for a in 0..3 {
            lo[a] = lo[a].min(v[a]);
            hi[a] = hi[a].max(v[a] + 1);
        }
    }
    if lo[0] == u32::MAX {
        (lo, hi) = ([0; 3], [grid.resolution(); 3]);
    }
    let (o, h) = (grid.origin().map(f64::from), f64::from(grid.voxel_size()));
    (
        core::array::from_fn(|a| o[a] + f64::from(lo[a]) * h),
        core::array::from_fn(|a| o[a] + f64::from(hi[a]) * h),
    )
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
            shadow_rays_reversed: false,
            scatter_offset: 1.0,
            offset_along_direction: false,
            framed: framed_box(grid),
            sggx: grid.sggx().is_some(),
        }
    }

    /// The same medium with one albedo everywhere, instead of the grid's.
    #[must_use]
    pub fn with_albedo(mut self, albedo: [f32; 3]) -> Self {
        self.albedo = [None; 3];
        self.constant_albedo = albedo;
        self
    }

    /// The same medium marched with `options` (fixed steps, Beer-Lambert, scalar lanes);
    /// `threads` does not matter here, since batches of rays run on the renderer's threads.
    #[must_use]
    pub fn with_options(mut self, options: MarchOptions) -> Self {
        self.options = options;
        self
    }

    /// The same medium with shadow rays marched from where they leave the grid back to the
    /// point they start from. The non-exponential model is not reciprocal, so this changes the
    /// image; by how much is what `nonexp chart reciprocity` shows.
    #[must_use]
    pub fn with_shadow_rays_reversed(mut self) -> Self {
        self.shadow_rays_reversed = true;
        self
    }

    /// The same medium with rays leaving a scattering event starting `voxels` voxel lengths
    /// from it (1 by default, the paper's rule; 0 is Mitsuba's, for comparing images with it).
    #[must_use]
    pub fn with_scatter_offset(mut self, voxels: f64) -> Self {
        self.scatter_offset = voxels;
        self
    }

    /// The same medium with rays leaving a scattering event offset along their own direction,
    /// as the paper does, instead of along the flake normal they reflected about.
    #[must_use]
    pub fn with_offset_along_direction(mut self) -> Self {
        self.offset_along_direction = true;
        self
    }

    /// The grid the medium reads its extinction, albedo and SGGX channels from.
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

    /// The options of a batch of rays: its lanes as the medium's options say, on the calling
    /// thread, since the renderer spreads its own work across threads.
    fn batch(&self) -> MarchOptions {
        self.options.one_thread()
    }

    /// The shadow-ray segment along `ray` out of the box, in the direction it is marched.
    fn shadow_segment(&self, ray: &Ray) -> Option<Segment> {
        let (seg, _) = self.segment(ray.origin, ray.dir)?;
        Some(if self.shadow_rays_reversed { Segment::new(seg.end, seg.start) } else { seg })
    }

    /// The phase function at `point` in `voxel`: SGGX diffuse microflakes where the grid
    /// carries SGGX matrices, isotropic otherwise. In a split voxel, the part holding `point`.
    #[must_use]
    pub fn phase(&self, voxel: [u32; 3], point: [f64; 3]) -> Phase {
        if !self.sggx {
            return Phase::Isotropic;
        }
        match (self.grid.sggx(), self.grid.slot_at(voxel, point)) {
            (Some(channels), Some(slot)) => Phase::SggxDiffuse(channels.map(|c| c.at(slot))),
            _ => Phase::Isotropic,
        }
    }

    /// The albedo at `point` in `voxel` (in a split voxel, of the part holding `point`).
    #[must_use]
    pub fn albedo(&self, voxel: [u32; 3], point: [f64; 3]) -> [f32; 3] {
        let slot = self.grid.slot_at(voxel, point);
        core::array::from_fn(|c| match (self.albedo[c], slot) {
            (Some(channel), Some(slot)) => channel.at(slot),
            _ => self.constant_albedo[c],
        })
    }
}

impl Scene for GridMedium<'_> {
    /// [`framed_box`].
    fn bounds(&self) -> ([f64; 3], [f64; 3]) {
        self.framed.0
    }

    fn framing(&self) -> Framing {
        self.framed.1
    }

    fn fly(&self, ray: &Ray, u: f32, counts: &mut Counts) -> Event {
        match GridMedium::fly(self, ray.origin, ray.dir, u, counts) {
            Flight::Escaped => Event::Escaped,
            Flight::Scattered { point, voxel } => {
                let (albedo, phase) = (self.albedo(voxel, point), self.phase(voxel, point));
                Event::Medium { point, albedo, phase }
            }
        }
    }

    /// The batch free flights of the rays that enter the box ([`sample_many_counted`]).
    fn flights(&self, rays: &[Ray], us: &[f32], out: &mut [Event], counts: &mut Counts) {
        let mut segments = Vec::with_capacity(rays.len());
        let mut inside = Vec::with_capacity(rays.len());
        let mut lane_us = Vec::with_capacity(rays.len());
        for (i, (ray, &u)) in rays.iter().zip(us).enumerate() {
            out[i] = Event::Escaped;
            if let Some((seg, start)) = self.segment(ray.origin, ray.dir) {
                segments.push(seg);
                inside.push((i, start));
                lane_us.push(u);
            }
        }
        let mut found = vec![None; segments.len()];
        sample_many_counted(self.grid, &segments, &lane_us, &self.batch(), &mut found, counts);
        for (f, &(i, start)) in found.iter().zip(&inside) {
            if let (Some(f), Some(ray)) = (f, rays.get(i)) {
                let point = add(ray.origin, ray.dir, start + f64::from(f.distance));
                let (albedo, phase) = (self.albedo(f.voxel, point), self.phase(f.voxel, point));
                out[i] = Event::Medium { point, albedo, phase };
            }
        }
    }

    /// The batch transmittances of the shadow rays that cross the box
    /// ([`transmittance_many_counted`]).
    fn transmittances(&self, rays: &[Ray], out: &mut [f32], counts: &mut Counts) {
        let mut segments = Vec::with_capacity(rays.len());
        let mut inside = Vec::with_capacity(rays.len());
        for (i, ray) in rays.iter().enumerate() {
            out[i] = 1.0;
            if let Some(seg) = self.shadow_segment(ray) {
                segments.push(seg);
                inside.push(i);
            }
        }
        let mut t = vec![1.0f32; segments.len()];
        transmittance_many_counted(self.grid, &segments, &self.batch(), &mut t, counts);
        for (&i, &t) in inside.iter().zip(&t) {
            out[i] = t;
        }
    }

    /// One voxel by default: the paper's rule against multiple scattering leaking through a
    /// surface.
    fn offset(&self, _event: &Event) -> f64 {
        self.scatter_offset * self.voxel_size()
    }

    fn offset_along_normal(&self) -> bool {
        !self.offset_along_direction
    }
}
