//! The albedo a voxel shows to the world outside the scene.
//!
//! The chords of [`crate::voxelize`] start inside each voxel, so they see every face in it
//! alike: the hidden top of a floor slab behind a brick facade counts as much as the brick. A
//! camera or a light outside the scene sees only what is not hidden. Here random lines from
//! outside the scene's box, uniform over lines (every surface element is hit in proportion to
//! its area and to how much of the outside sees it), find their first triangle; its colour is
//! credited to the payload slot that holds the hit point (the part of a split voxel on the
//! hit's side). A voxel's albedo is the mean over those hits, with the chords' mean as a prior
//! worth [`CHORD_PRIOR_HITS`] hits, so voxels the outside never sees keep the chords' colour.

use nonexp_core::rng::SplitMix64;
use nonexp_grid::SparseGrid;
use nonexp_simd::Segment;
use rayon::prelude::*;

use crate::mesh::{Mesh, RayCaster};
use crate::vec3::{cross, dot};

/// How many exterior hits the chords' mean colour counts for in a voxel's albedo.
pub const CHORD_PRIOR_HITS: f64 = 2.0;

/// Lines cast per task; each task draws from its own generator, so the result does not
/// depend on the number of threads.
pub const LINES_PER_TASK: u64 = 4096;

/// Colours voted for, per payload slot: weighted sums and the weights.
#[derive(Clone, Debug, PartialEq)]
pub struct ColourVotes {
    /// Per slot, the sum of `weight * colour` over its votes (linear RGB, unclamped).
    pub colour: Vec<[f64; 3]>,
    /// Per slot, the sum of its votes' weights: 0 where nothing voted, so the mean is left to
    /// the prior.
    pub weight: Vec<f64>,
}

impl ColourVotes {
    /// No votes yet for `slots` payload slots.
    #[must_use]
    pub fn new(slots: usize) -> Self {
        ColourVotes { colour: vec![[0.0; 3]; slots], weight: vec![0.0; slots] }
    }

    /// Adds a vote of `weight` for `colour` to `slot` (ignored outside the slots).
    pub fn add(&mut self, slot: u32, colour: [f32; 3], weight: f64) {
        if let (Some(sum), Some(w)) =
            (self.colour.get_mut(slot as usize), self.weight.get_mut(slot as usize))
        {
            for (s, c) in sum.iter_mut().zip(colour) {
                *s += weight * f64::from(c);
            }
            *w += weight;
        }
    }

    /// Both tallies summed slot by slot: how per-thread votes combine. Meant for tallies of
    /// the same slots; slots of `other` beyond `self`'s are dropped.
    #[must_use]
    pub fn merge(mut self, other: ColourVotes) -> Self {
        for (a, b) in self.colour.iter_mut().zip(&other.colour) {
            for c in 0..3 {
                a[c] += b[c];
            }
        }
        for (a, b) in self.weight.iter_mut().zip(&other.weight) {
            *a += b;
        }
        self
    }

    /// Each slot's vote-weighted mean colour, with `prior` (one colour per slot) counted as
    /// `prior_weight` votes, clamped to `[0, 1]`.
    #[must_use]
    pub fn mean_with_prior(&self, prior: &[[f32; 3]], prior_weight: f64) -> Vec<[f32; 3]> {
        prior
            .iter()
            .zip(self.colour.iter().zip(&self.weight))
            .map(|(p, (sum, &weight))| {
                core::array::from_fn(|c| {
                    let v = (sum[c] + prior_weight * f64::from(p[c])) / (weight + prior_weight);
                    v.clamp(0.0, 1.0) as f32
                })
            })
            .collect()
    }
}

/// A unit vector uniform on the sphere and two unit vectors completing it to an orthonormal
/// frame.
fn direction_and_frame(r: &mut SplitMix64) -> ([f64; 3], [f64; 3], [f64; 3]) {
    let z = r.uniform(-1.0, 1.0);
    let phi = r.uniform(0.0, core::f64::consts::TAU);
    let s = (1.0 - z * z).max(0.0).sqrt();
    let d = [s * phi.cos(), s * phi.sin(), z];
    let helper = if d[0].abs() < 0.9 { [1.0, 0.0, 0.0] } else { [0.0, 1.0, 0.0] };
    let u = cross(d, helper);
    let len = dot(u, u).sqrt();
    let u = u.map(|c| c / len);
    (d, u, cross(d, u))
}

/// Random lines through the sphere around a grid's box, uniform over lines: each starts
/// outside the sphere and is long enough to leave it.
#[derive(Clone, Copy, Debug)]
pub struct ExteriorLines {
    centre: [f64; 3],
    radius: f64,
}

/// One line: `start + t dir` for `t` in `[0, length]`, `dir` unit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Line {
    /// A point outside the sphere around the grid, world units.
    pub start: [f64; 3],
    /// Unit direction.
    pub dir: [f64; 3],
    /// World distance from `start` to past the far side of the sphere, so the line crosses the
    /// whole grid.
    pub length: f64,
}

impl Line {
    /// The first triangle along the line: distance and triangle.
    #[must_use]
    pub fn first_hit(&self, caster: &RayCaster) -> Option<(f64, u32)> {
        let to32 = |v: [f64; 3]| v.map(|c| c as f32);
        let (t, tri) = caster.first_hit(to32(self.start), to32(self.dir), self.length as f32)?;
        Some((f64::from(t), tri))
    }

    /// `start + t dir`.
    #[must_use]
    pub fn at(&self, t: f64) -> [f64; 3] {
        core::array::from_fn(|i| self.start[i] + t * self.dir[i])
    }

    /// The whole line as a segment.
    #[must_use]
    pub fn segment(&self) -> Segment {
        let to32 = |v: [f64; 3]| v.map(|c| c as f32);
        Segment::new(to32(self.start), to32(self.at(self.length)))
    }
}

impl ExteriorLines {
    /// Lines around `grid`: the sphere is the one circumscribing its box, so every line that
    /// meets the box is drawn with the same density.
    #[must_use]
    pub fn around(grid: &SparseGrid) -> Self {
        let edge = f64::from(grid.resolution()) * f64::from(grid.voxel_size());
        let centre = grid.origin().map(|o| f64::from(o) + 0.5 * edge);
        ExteriorLines { centre, radius: 0.5 * edge * 3f64.sqrt() }
    }

    /// A direction uniform on the sphere, then a point uniform on the disk across it through
    /// the centre.
    pub fn draw(&self, r: &mut SplitMix64) -> Line {
        let (dir, u, v) = direction_and_frame(r);
        let (rho, theta) =
            (self.radius * r.next_f64().sqrt(), r.uniform(0.0, core::f64::consts::TAU));
        let (a, b) = (rho * theta.cos(), rho * theta.sin());
        let start = core::array::from_fn(|i| {
            self.centre[i] + a * u[i] + b * v[i] - 1.01 * self.radius * dir[i]
        });
        Line { start, dir, length: 2.02 * self.radius }
    }

    /// The generator of task `task` of a run seeded with `seed`.
    #[must_use]
    pub fn task_rng(seed: u64, task: u64) -> SplitMix64 {
        SplitMix64::keyed(seed, task, 0x0005_EE0F_01DE)
    }
}

/// Tasks of at most [`LINES_PER_TASK`] lines covering `lines`: `(task, lines in it)`.
pub fn tasks(lines: u64) -> impl ParallelIterator<Item = (u64, u64)> {
    (0..lines.div_ceil(LINES_PER_TASK))
        .into_par_iter()
        .map(move |task| (task, LINES_PER_TASK.min(lines - task * LINES_PER_TASK)))
}

/// Casts `lines` random lines through the sphere around `grid`'s box and credits each first
/// hit's colour to the payload slot holding it, one vote per hit.
#[must_use]
pub fn exterior_hits(
    mesh: &Mesh,
    caster: &RayCaster,
    grid: &SparseGrid,
    lines: u64,
    seed: u64,
) -> ColourVotes {
    let slots = grid.payload_slots() as usize;
    let origin = grid.origin().map(f64::from);
    let (n, s) = (grid.resolution(), f64::from(grid.voxel_size()));
    let lines_around = ExteriorLines::around(grid);
    tasks(lines)
        .fold(
            || ColourVotes::new(slots),
            |mut acc, (task, count)| {
                let mut r = ExteriorLines::task_rng(seed, task);
                for _ in 0..count {
                    let line = lines_around.draw(&mut r);
                    let Some((t, tri)) = line.first_hit(caster) else { continue };
                    let point = line.at(t);
                    let cell = core::array::from_fn(|i| {
                        ((point[i] - origin[i]) / s).floor().clamp(0.0, f64::from(n - 1)) as u32
                    });
                    let Some(slot) = grid.slot_at(cell, point) else { continue };
                    acc.add(slot, mesh.colour_at(tri, point), 1.0);
                }
                acc
            },
        )
        .reduce(|| ColourVotes::new(slots), ColourVotes::merge)
}
