//! Prefiltering: fitting `sigma_t` and `gamma` per voxel so the grid's transmittance matches
//! the triangle scene's (DESIGN.md §2, step 4).
//!
//! Each epoch every occupied voxel anchors one fresh random segment ([`segments`]); segments
//! go to the optimiser in batches (16000 by default, as in the paper), each batch one Adam
//! step on the L1 loss `sum |T - T_ref|`. Work inside a batch is spread over all cores; every
//! random number comes from a stream keyed by `(seed, epoch, voxel)`, so a fit is the same
//! whatever the thread count. The held-out loss uses segments drawn once from another stream,
//! never trained on, with a finer reference (more jittered rays).

pub mod adam;
pub mod gradient;
pub mod segments;
pub mod snap;

use std::time::Instant;

use crate::error::Result;
use nonexp_core::rng::SplitMix64;
use nonexp_grid::{GridBuilder, SparseGrid, SGGX_CHANNELS};
use nonexp_simd::sggx::projected_area;
use nonexp_simd::traverse::{crossings, samples, Crossing, Sample};
use nonexp_simd::Segment;
use rayon::prelude::*;

use self::adam::Adam;
use self::gradient::{
    backward, backward_x8, l1_slope, transmittance, transmittance_x8, Contribution, Params,
    Stencil, LANES, LOG_DEPTH_RANGE,
};
use self::segments::{anchored_segment, reference, rng, Frame};
use crate::mesh::RayCaster;
use crate::voxel_class::VoxelClass;

/// Random streams: training epochs use `TRAIN + epoch`.
const STREAM_SHUFFLE: u64 = 1 << 40;
const STREAM_HELDOUT: u64 = 2 << 40;
const STREAM_TRAIN: u64 = 0;
/// Segments per parallel task.
const SLICE: usize = 256;

/// The transmittance models a fit can fit.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Model {
    /// Beer-Lambert: `gamma` held at 1.
    Exp,
    /// The paper's model: `sigma_t` and `gamma` per voxel.
    Nonexp,
    /// [`Model::Nonexp`] on a grid whose mixed-normal voxels are split in two parts
    /// ([`crate::split_plane`]), each part with its own `sigma_t`, `gamma` and SGGX matrix.
    NonexpSplit,
}

impl Model {
    /// Every model, in the order reports list them.
    pub const ALL: [Model; 3] = [Model::Exp, Model::Nonexp, Model::NonexpSplit];
    /// The command-line name.
    pub fn name(self) -> &'static str {
        match self {
            Model::Exp => "exp",
            Model::Nonexp => "nonexp",
            Model::NonexpSplit => "nonexp-split",
        }
    }
    /// Why this model cannot fit `grid`: a split grid is the split model's alone, and that
    /// model needs one (its parts come from the voxelizer's hits).
    pub fn mismatch(self, grid: &SparseGrid) -> Option<String> {
        match (self, grid.splits().len()) {
            (Model::NonexpSplit, 0) => Some(
                "the grid has no split voxels; --model nonexp-split needs a grid from 'nonexp voxelize --split'"
                    .to_string(),
            ),
            (Model::Exp | Model::Nonexp, k) if k > 0 => Some(format!(
                "the grid has {k} split voxels (from 'nonexp voxelize --split'); fit it with --model nonexp-split, or voxelize without --split for --model {}",
                self.name()
            )),
            _ => None,
        }
    }
    /// `options` for this model (which differ by whether `gamma` is fitted; the split is the
    /// grid's).
    #[must_use]
    pub fn options(self, options: &FitOptions) -> FitOptions {
        FitOptions { exponential: self == Model::Exp, ..options.clone() }
    }
}

/// How [`Problem::fit`] optimises, and how it measures the result.
#[derive(Clone, Debug)]
pub struct FitOptions {
    /// Beer-Lambert (`gamma` held at 1) instead of the non-exponential model.
    pub exponential: bool,
    /// Passes over the occupied voxels, each anchoring one fresh segment per voxel; 0 fits
    /// nothing and reports the losses of the starting point.
    pub epochs: u32,
    /// Segments per Adam step.
    pub batch: usize,
    /// Learning rate of `ln(sigma_t s)` at the start; it decays geometrically to
    /// `lr * lr_final` at the last step.
    pub lr_depth: f64,
    /// Learning rate of `gamma` at the start (same decay).
    pub lr_gamma: f64,
    /// Factor both learning rates have decayed by at the last step: 1 keeps them constant.
    pub lr_final: f64,
    /// Jittered rays per training segment.
    pub jitter_rays: u32,
    /// Segments of the held-out loss, drawn once and never trained on (0 counts as 1).
    pub heldout_segments: usize,
    /// Jittered rays per held-out segment: more than [`FitOptions::jitter_rays`], so the
    /// held-out loss measures the fit and not the noise of its reference.
    pub heldout_rays: u32,
    /// Keys every random stream of the fit: the same seed gives the same fit whatever the
    /// thread count.
    pub seed: u64,
    /// Fixed-step trilinear marching with steps of this many voxel lengths (the paper's
    /// estimator) instead of the exact voxel DDA.
    pub march: Option<f32>,
    /// After the fit, modes within this distance of 0 or 1 become exactly 0 or 1
    /// ([`snap::snap_modes`]); the held-out loss is evaluated on both sides.
    pub snap_modes: Option<f64>,
}

impl Default for FitOptions {
    fn default() -> Self {
        FitOptions {
            exponential: false,
            epochs: 256,
            batch: 16_000,
            lr_depth: 0.1,
            lr_gamma: 0.05,
            lr_final: 0.1,
            jitter_rays: 8,
            heldout_segments: 32_768,
            heldout_rays: 32,
            seed: 1,
            march: None,
            snap_modes: None,
        }
    }
}

/// The loss of one Adam step.
#[derive(Clone, Copy, Debug)]
pub struct Record {
    /// Adam steps before this one, counted across epochs.
    pub iteration: u32,
    /// The epoch the step belongs to, from 0.
    pub epoch: u32,
    /// Mean `|T - T_ref|` over the batch, before the step.
    pub batch_l1: f64,
}

/// What [`Problem::fit`] found, and what it cost.
#[derive(Clone, Debug)]
pub struct FitReport {
    /// The fitted parameters, after any snapping of modes: what [`Problem::fitted_grid`] takes.
    pub params: Params,
    /// One per Adam step, in order: the loss curve.
    pub records: Vec<Record>,
    /// Mean training loss over the last epoch.
    pub train_l1: f64,
    /// Mean held-out loss before and after fitting.
    pub initial_heldout_l1: f64,
    /// The loss of the returned parameters, after any snapping of modes.
    pub heldout_l1: f64,
    /// The loss of the fitted parameters before snapping (equal to `heldout_l1` when nothing
    /// was snapped).
    pub heldout_l1_before_snap: f64,
    /// Modes that snapping moved onto 0 or 1.
    pub snapped_voxels: usize,
    /// Seconds the fit took, held-out evaluations included.
    pub wall_s: f64,
    /// Seconds of the appearance step ([`crate::appearance`]) that followed the fit, if one
    /// did (the fit itself leaves it `None`).
    pub appearance_s: Option<f64>,
    /// Share of thread time spent on reference visibility (ray casting).
    pub reference_share: f64,
    /// Share of non-exponential segments whose adjoint needed recomputed states.
    pub fallback_share: f64,
    /// Training segments per epoch: one per occupied voxel.
    pub segments_per_epoch: usize,
    /// The held-out loss split by the class of each segment's anchor voxel, in the order of
    /// [`VoxelClass::ALL`]; `None` for grids without SGGX matrices (no normal statistics).
    pub heldout_by_class: Option<[ClassLoss; VoxelClass::COUNT]>,
}

/// The held-out loss of the segments anchored in voxels of one [`VoxelClass`].
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ClassLoss {
    /// Occupied voxels of the class.
    pub voxels: usize,
    /// Held-out segments anchored in them.
    pub segments: usize,
    /// Mean loss of those segments before the fit (NaN without segments).
    pub initial_l1: f64,
    /// Mean loss of those segments with the returned parameters.
    pub l1: f64,
}

impl FitReport {
    /// Minimum, quartiles and maximum of the fitted modes (how linear the fit went); empty
    /// when no mode is finite.
    #[must_use]
    pub fn gamma_quartiles(&self) -> Vec<f64> {
        let mut v: Vec<f64> = self.params.gamma.iter().copied().filter(|x| x.is_finite()).collect();
        v.sort_by(f64::total_cmp);
        if v.is_empty() {
            return Vec::new();
        }
        let at = |q: f64| {
            v.get(((v.len() - 1) as f64 * q).round() as usize).copied().unwrap_or(f64::NAN)
        };
        [0.0, 0.25, 0.5, 0.75, 1.0].into_iter().map(at).collect()
    }
}

/// Segments never trained on, with references cast once.
struct Heldout {
    anchors: Vec<(usize, u32)>,
    references: Vec<f64>,
}

/// What every slice of one pass over segments shares.
#[derive(Clone, Copy)]
struct Pass<'a> {
    params: &'a Params,
    options: &'a FitOptions,
    /// The random stream the segments are drawn from.
    stream: u64,
    /// Jittered rays per reference that is not known yet.
    rays: u32,
    /// Gradients too (training), or only the loss (held-out).
    grad: bool,
}

/// What one slice of a batch returns.
#[derive(Default)]
struct Partial {
    contributions: Vec<Contribution>,
    loss: f64,
    /// Loss and segments per class of the anchor voxel (when the problem has classes).
    class_loss: [f64; VoxelClass::COUNT],
    class_segments: [usize; VoxelClass::COUNT],
    fallbacks: u64,
    reference_s: f64,
    total_s: f64,
}

impl Partial {
    fn add_loss(&mut self, class: Option<VoxelClass>, loss: f64) {
        self.loss += loss;
        if let Some(c) = class {
            self.class_loss[c.index()] += loss;
            self.class_segments[c.index()] += 1;
        }
    }
}

/// A held-out loss: the mean, and per class the mean and the number of segments.
struct HeldoutL1 {
    mean: f64,
    by_class: [(f64, usize); VoxelClass::COUNT],
}

/// The fitting problem: the grid's structure and placement, the anchors, and the triangles.
pub struct Problem<'a> {
    /// The triangles, for the reference transmittance of every segment.
    pub caster: &'a RayCaster,
    /// The voxelized grid: which voxels are occupied, their splits, and the starting
    /// `sigma_t` (its `gamma` is read by [`Problem::grid_params`], not by the fit).
    pub structure: &'a SparseGrid,
    /// Each occupied voxel's coordinates, indexed by slot: the anchors of the segments.
    pub coordinates: Vec<[u32; 3]>,
    /// The grid's placement in the world, shared with the references.
    pub frame: Frame,
    /// Each voxel's SGGX matrix (from the grid), when extinction depends on direction.
    pub sggx: Option<Vec<[f32; 6]>>,
    /// Each voxel's class by its normals, for the held-out loss by class (grids with SGGX
    /// matrices, whether or not the fit uses them).
    pub classes: Option<Vec<VoxelClass>>,
}

impl<'a> Problem<'a> {
    /// The problem of fitting `structure` to the mesh behind `caster`; it direction-weights
    /// extinction by the grid's SGGX matrices when it has them (see [`Problem::isotropic`]).
    pub fn new(structure: &'a SparseGrid, caster: &'a RayCaster) -> Problem<'a> {
        let sggx: Option<Vec<[f32; 6]>> = structure.sggx().map(|channels| {
            (0..structure.payload_slots()).map(|slot| channels.map(|c| c.at(slot))).collect()
        });
        let occupied = structure.occupied_voxels() as usize;
        Problem {
            caster,
            structure,
            coordinates: structure.occupied_coordinates(),
            frame: Frame { origin: structure.origin(), voxel_size: structure.voxel_size() },
            classes: sggx.as_ref().map(|m| {
                let whole = m.iter().take(occupied).enumerate();
                whole.map(|(slot, &s)| Self::class_of(structure, slot as u32, s)).collect()
            }),
            sggx,
        }
    }

    /// A voxel's class: by its matrix, and mixed-normal for a split voxel, whose parts' matrices
    /// are those of its faces.
    fn class_of(structure: &SparseGrid, slot: u32, sggx: [f32; 6]) -> VoxelClass {
        match structure.splits().of(slot, structure.occupied_voxels()) {
            Some(_) => VoxelClass::MixedNormals,
            None => VoxelClass::of(sggx),
        }
    }

    /// The class of voxel `slot`, if the grid has normal statistics.
    fn class(&self, slot: u32) -> Option<VoxelClass> {
        self.classes.as_ref().and_then(|c| c.get(slot as usize).copied())
    }

    /// Ignores the grid's SGGX matrices: every voxel's extinction the same in all directions.
    #[must_use]
    pub fn isotropic(mut self) -> Self {
        self.sggx = None;
        self
    }

    /// Starting point: the grid's `sigma_t` and `gamma = 1`.
    pub fn initial_params(&self) -> Params {
        let mut params = self.grid_params();
        params.gamma.fill(1.0);
        params
    }

    /// The grid's own `sigma_t` and `gamma`: what a fitted grid read back from its file holds.
    /// One entry per payload slot: split voxels have a second part.
    pub fn grid_params(&self) -> Params {
        let s = f64::from(self.frame.voxel_size);
        let slots = 0..self.structure.payload_slots();
        let log_depth = slots
            .clone()
            .map(|slot| {
                (f64::from(self.structure.sigma_t().at(slot)) * s)
                    .ln()
                    .clamp(LOG_DEPTH_RANGE.0, LOG_DEPTH_RANGE.1)
            })
            .collect();
        let gamma = slots.map(|slot| f64::from(self.structure.gamma().at(slot))).collect();
        Params::new(log_depth, gamma)
    }

    /// The held-out loss of `params` on the set a fit with `options` evaluates: to check a
    /// written grid against its fit's report without fitting again.
    pub fn heldout_loss(&self, params: &Params, options: &FitOptions) -> f64 {
        self.heldout_l1(params, &self.heldout_set(options), options).mean
    }

    /// The segment anchored at voxel `slot` for draw `index` of `stream`, and the generator
    /// its reference continues from (so a reference computed once is the one `slice` would get).
    fn segment(
        &self,
        seed: u64,
        stream: u64,
        index: usize,
        slot: u32,
    ) -> Option<(Segment, SplitMix64)> {
        let &voxel = self.coordinates.get(slot as usize)?;
        let mut r = rng(seed, stream, index as u64);
        Some((anchored_segment(&self.frame, voxel, &mut r), r))
    }

    /// Loss and gradient contributions of the segments anchored at `anchors` (slots);
    /// `known` holds their references where already cast.
    fn slice(&self, pass: &Pass<'_>, anchors: &[(usize, u32)], known: Option<&[f64]>) -> Partial {
        let grid = self.structure;
        match pass.options.march {
            Some(h) => self.slice_with(pass, anchors, known, |seg, out: &mut Vec<Sample>| {
                samples(grid, seg, h, out).is_ok()
            }),
            None => self.slice_with(pass, anchors, known, |seg, out: &mut Vec<Crossing>| {
                crossings(grid, seg, out).is_ok()
            }),
        }
    }

    /// [`Self::slice`] for one kind of step: `collect` appends a segment's steps (exact
    /// crossings or fixed-step samples).
    fn slice_with<S: Stencil>(
        &self,
        pass: &Pass<'_>,
        anchors: &[(usize, u32)],
        known: Option<&[f64]>,
        collect: impl Fn(&Segment, &mut Vec<S>) -> bool,
    ) -> Partial {
        let Pass { params, options, stream, rays, grad } = *pass;
        let start = Instant::now();
        let mut out = Partial::default();
        let mut states = Vec::new();
        // The steps of all segments in one buffer (no allocation per segment). Exponential
        // segments are done at once; non-exponential ones wait and go through the 8-lane path
        // at the end.
        let mut steps: Vec<S> = Vec::new();
        let mut waiting: Vec<(usize, usize, f64, Option<VoxelClass>)> = Vec::new();
        let inv_voxel = 1.0 / f64::from(self.frame.voxel_size);
        for (i, &(index, slot)) in anchors.iter().enumerate() {
            let Some((seg, mut r)) = self.segment(options.seed, stream, index, slot) else {
                continue;
            };
            let t_ref = match known.and_then(|k| k.get(i)) {
                Some(&t_ref) => t_ref,
                None => {
                    let before = Instant::now();
                    let t_ref = f64::from(reference(self.caster, &self.frame, &seg, rays, &mut r));
                    out.reference_s += before.elapsed().as_secs_f64();
                    t_ref
                }
            };
            let first = steps.len();
            collect(&seg, &mut steps);
            if let (Some(sggx), Some(w)) = (&self.sggx, seg.direction()) {
                // Direction-dependent extinction: each voxel's projected area along the segment.
                for st in steps.iter_mut().skip(first) {
                    st.scale_extinction(|slot| {
                        sggx.get(slot as usize).map_or(1.0, |&s| projected_area(s, w))
                    });
                }
            }
            if !options.exponential {
                waiting.push((first, steps.len() - first, t_ref, self.class(slot)));
                continue;
            }
            let own = &steps[first..];
            let t = transmittance(params, own, inv_voxel, true);
            out.add_loss(self.class(slot), (t - t_ref).abs());
            if grad {
                backward(
                    params,
                    own,
                    inv_voxel,
                    true,
                    t,
                    l1_slope(t, t_ref),
                    &mut states,
                    &mut out.contributions,
                );
            }
            steps.truncate(first);
        }
        // Lanes of a packet run in lockstep for the longest of them: packing segments of similar
        // length together keeps the lanes busy (the order does not change any result).
        waiting.sort_by_key(|w| w.1);
        let mut lane_states = Vec::new();
        for group in waiting.chunks(LANES) {
            let mut segments: [&[S]; LANES] = [&[]; LANES];
            let mut references = [(0.0f64, None); LANES];
            for (k, &(first, len, t_ref, class)) in group.iter().enumerate() {
                if let (Some(s), Some(r)) = (segments.get_mut(k), references.get_mut(k)) {
                    *s = &steps[first..first + len];
                    *r = (t_ref, class);
                }
            }
            let n = group.len();
            run_packet(
                params,
                &segments[..n],
                &references[..n],
                inv_voxel,
                grad,
                &mut lane_states,
                &mut out,
            );
        }
        out.total_s = start.elapsed().as_secs_f64();
        out
    }

    /// Runs `slice` over `anchors` (with their `known` references, if any) on all cores.
    fn parallel(
        &self,
        pass: &Pass<'_>,
        anchors: &[(usize, u32)],
        known: Option<&[f64]>,
    ) -> Vec<Partial> {
        // A fixed slice size, not one derived from the thread count: slices fix the order of
        // the gradient sums and the packing of lanes, so this keeps results thread-independent.
        match known {
            Some(k) => anchors
                .par_chunks(SLICE)
                .zip(k.par_chunks(SLICE))
                .map(|(a, k)| self.slice(pass, a, Some(k)))
                .collect(),
            None => anchors.par_chunks(SLICE).map(|a| self.slice(pass, a, None)).collect(),
        }
    }

    /// The held-out segments (from their own stream) and their references, cast once for the
    /// losses before and after the fit.
    fn heldout_set(&self, options: &FitOptions) -> Heldout {
        let n = options.heldout_segments.max(1);
        let m = self.coordinates.len() as u64;
        let anchors: Vec<(usize, u32)> = (0..n)
            .map(|i| {
                (i, (rng(options.seed, STREAM_HELDOUT + 1, i as u64).next_u64() % m.max(1)) as u32)
            })
            .collect();
        let references = anchors
            .par_iter()
            .map(|&(index, slot)| match self.segment(options.seed, STREAM_HELDOUT, index, slot) {
                Some((seg, mut r)) => f64::from(reference(
                    self.caster,
                    &self.frame,
                    &seg,
                    options.heldout_rays,
                    &mut r,
                )),
                None => 1.0,
            })
            .collect();
        Heldout { anchors, references }
    }

    /// Mean loss on the held-out set, and per class.
    fn heldout_l1(&self, params: &Params, set: &Heldout, options: &FitOptions) -> HeldoutL1 {
        let pass = Pass {
            params,
            options,
            stream: STREAM_HELDOUT,
            rays: options.heldout_rays,
            grad: false,
        };
        let parts = self.parallel(&pass, &set.anchors, Some(&set.references));
        let mut by_class = [(0.0, 0usize); VoxelClass::COUNT];
        for p in &parts {
            for (c, acc) in by_class.iter_mut().enumerate() {
                acc.0 += p.class_loss[c];
                acc.1 += p.class_segments[c];
            }
        }
        HeldoutL1 {
            mean: parts.iter().map(|p| p.loss).sum::<f64>() / set.anchors.len().max(1) as f64,
            by_class: by_class.map(|(loss, n)| (if n > 0 { loss / n as f64 } else { f64::NAN }, n)),
        }
    }

    /// Voxels per class, in the order of [`VoxelClass::ALL`].
    fn class_voxels(&self) -> Option<[usize; VoxelClass::COUNT]> {
        let classes = self.classes.as_ref()?;
        let mut counts = [0usize; VoxelClass::COUNT];
        for c in classes {
            counts[c.index()] += 1;
        }
        Some(counts)
    }

    /// Fits; `progress(epoch, last batch loss)` is called after every step.
    pub fn fit(&self, options: &FitOptions, mut progress: impl FnMut(u32, f64)) -> FitReport {
        let start = Instant::now();
        let m = self.coordinates.len();
        let slots = self.structure.payload_slots() as usize;
        let mut params = self.initial_params();
        let heldout = self.heldout_set(options);
        let initial = self.heldout_l1(&params, &heldout, options);
        let mut adam_depth = Adam::new(slots);
        let mut adam_gamma = Adam::new(slots);
        let batch = options.batch.max(1);
        let steps_per_epoch = m.div_ceil(batch).max(1);
        let total_steps = (steps_per_epoch as f64 * f64::from(options.epochs)).max(1.0);
        let mut grad_depth = vec![0.0; slots];
        let mut grad_gamma = vec![0.0; slots];
        let mut records = Vec::new();
        let (mut train_l1, mut fallbacks, mut nonexp_segments) = (0.0, 0u64, 0u64);
        let (mut reference_s, mut total_s) = (0.0, 0.0);
        let mut order: Vec<u32> = (0..m as u32).collect();
        let mut iteration = 0u32;
        for epoch in 0..options.epochs {
            shuffle(&mut order, &mut rng(options.seed, STREAM_SHUFFLE, u64::from(epoch)));
            let anchors: Vec<(usize, u32)> =
                order.iter().map(|&slot| (slot as usize, slot)).collect();
            let mut epoch_loss = 0.0;
            for batch_anchors in anchors.chunks(batch) {
                let pass = Pass {
                    params: &params,
                    options,
                    stream: STREAM_TRAIN + u64::from(epoch),
                    rays: options.jitter_rays,
                    grad: true,
                };
                let parts = self.parallel(&pass, batch_anchors, None);
                grad_depth.iter_mut().for_each(|g| *g = 0.0);
                grad_gamma.iter_mut().for_each(|g| *g = 0.0);
                let mut loss = 0.0;
                for p in &parts {
                    loss += p.loss;
                    fallbacks += p.fallbacks;
                    reference_s += p.reference_s;
                    total_s += p.total_s;
                    for &(slot, da, dg) in &p.contributions {
                        if let (Some(a), Some(g)) =
                            (grad_depth.get_mut(slot as usize), grad_gamma.get_mut(slot as usize))
                        {
                            *a += da;
                            *g += dg;
                        }
                    }
                }
                if !options.exponential {
                    nonexp_segments += batch_anchors.len() as u64;
                }
                let decay = options.lr_final.powf(f64::from(iteration) / total_steps);
                adam_depth.step(
                    &mut params.log_depth,
                    &grad_depth,
                    options.lr_depth * decay,
                    LOG_DEPTH_RANGE.0,
                    LOG_DEPTH_RANGE.1,
                );
                params.sync();
                if !options.exponential {
                    adam_gamma.step(
                        &mut params.gamma,
                        &grad_gamma,
                        options.lr_gamma * decay,
                        0.0,
                        1.0,
                    );
                }
                let batch_l1 = loss / batch_anchors.len() as f64;
                records.push(Record { iteration, epoch, batch_l1 });
                epoch_loss += loss;
                iteration += 1;
                progress(epoch, batch_l1);
            }
            train_l1 = epoch_loss / m.max(1) as f64;
        }
        let before_snap = self.heldout_l1(&params, &heldout, options);
        let heldout_l1_before_snap = before_snap.mean;
        let snapped_voxels =
            options.snap_modes.map_or(0, |eps| snap::snap_modes(&mut params.gamma, eps));
        let last = if snapped_voxels > 0 {
            self.heldout_l1(&params, &heldout, options)
        } else {
            before_snap
        };
        let heldout_by_class = self.class_voxels().map(|voxels| {
            core::array::from_fn(|c| ClassLoss {
                voxels: voxels[c],
                segments: last.by_class[c].1,
                initial_l1: initial.by_class[c].0,
                l1: last.by_class[c].0,
            })
        });
        FitReport {
            params,
            records,
            train_l1,
            initial_heldout_l1: initial.mean,
            heldout_l1: last.mean,
            heldout_l1_before_snap,
            snapped_voxels,
            wall_s: start.elapsed().as_secs_f64(),
            appearance_s: None,
            reference_share: if total_s > 0.0 { reference_s / total_s } else { 0.0 },
            fallback_share: if nonexp_segments > 0 {
                fallbacks as f64 / nonexp_segments as f64
            } else {
                0.0
            },
            segments_per_epoch: m,
            heldout_by_class,
        }
    }

    /// The fitted grid: the structure, splits and placement of the input, the fitted `sigma_t`
    /// (world units) and `gamma` (stored once when constant), and the input's other channels.
    pub fn fitted_grid(&self, params: &Params) -> Result<SparseGrid> {
        let s = f64::from(self.frame.voxel_size);
        let sigma_of = |a: f64| ((a.exp() / s) as f32).max(f32::MIN_POSITIVE);
        let mut builder = GridBuilder::new(self.structure.resolution())?;
        for (slot, c) in self.coordinates.iter().enumerate() {
            let g = params.gamma[slot] as f32;
            builder.insert(c[0], c[1], c[2], sigma_of(params.log_depth[slot]), g);
        }
        let mut grid = builder
            .build()
            .with_placement(self.frame.origin, self.frame.voxel_size)?
            .with_scene_bounds(self.structure.scene_bounds())?;
        if !self.structure.splits().is_empty() {
            grid = grid.split(self.structure.splits().to_list())?;
            grid.set_channel(
                nonexp_grid::ChannelKind::SigmaT,
                params.log_depth.iter().map(|&a| sigma_of(a)).collect(),
            )?;
            grid.set_channel(
                nonexp_grid::ChannelKind::Gamma,
                params.gamma.iter().map(|&g| g as f32).collect(),
            )?;
        }
        // A fit that ignored the SGGX matrices must not hand them on: its sigma_t means the
        // isotropic extinction.
        for (kind, data) in self
            .structure
            .extra_channels()
            .iter()
            .filter(|(k, _)| self.sggx.is_some() || !SGGX_CHANNELS.contains(k))
        {
            let values = (0..self.structure.payload_slots()).map(|slot| data.at(slot)).collect();
            grid.add_channel(*kind, values)?;
        }
        Ok(grid)
    }
}

/// Loss (into the class of each lane's anchor) and, with `grad`, gradient contributions of up
/// to [`LANES`] non-exponential segments in one SIMD packet.
fn run_packet<S: Stencil>(
    params: &Params,
    segments: &[&[S]],
    references: &[(f64, Option<VoxelClass>)],
    inv_voxel: f64,
    grad: bool,
    states: &mut Vec<[f32; LANES]>,
    out: &mut Partial,
) {
    let lanes: [&[S]; LANES] = core::array::from_fn(|k| segments.get(k).copied().unwrap_or(&[]));
    let n = segments.len().min(LANES);
    let t = transmittance_x8(params, &lanes[..n], inv_voxel, states);
    let mut d_t = [0.0f64; LANES];
    for (k, &(t_ref, class)) in references.iter().enumerate().take(n) {
        out.add_loss(class, (t[k] - t_ref).abs());
        d_t[k] = l1_slope(t[k], t_ref);
    }
    if grad {
        out.fallbacks += u64::from(
            backward_x8(params, &lanes[..n], inv_voxel, &d_t, states, &mut out.contributions)
                .count_ones(),
        );
    }
}

/// Fisher-Yates.
fn shuffle(v: &mut [u32], r: &mut nonexp_core::rng::SplitMix64) {
    for i in (1..v.len()).rev() {
        let j = (r.next_u64() % (i as u64 + 1)) as usize;
        v.swap(i, j);
    }
}
