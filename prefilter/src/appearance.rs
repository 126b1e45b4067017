//! The albedo of a fitted grid, chosen so that a ray from outside meets, where the grid
//! scatters it, the colour the mesh shows along the same ray.
//!
//! Fitting moves extinction between voxels: at coarse resolutions a facade voxel may become
//! thinner and the voxel behind it, which holds the floor slabs inside, thicker. Light then
//! scatters in the slab voxel and takes its white, where the mesh shows brick. Here random
//! lines from outside the scene ([`crate::visible_albedo::ExteriorLines`]) are marched through
//! the fitted grid with the model it is rendered with; each payload slot the line crosses takes
//! the share `T_in - T_out` of the line's scattering that happens in it, and that share votes
//! for the colour of the first triangle the same line hits in the mesh. A slot's albedo is the
//! vote-weighted mean colour, with its voxelization albedo as a prior worth
//! [`PRIOR_WEIGHT`] full votes. Lines that miss the mesh vote for nothing: where the grid
//! scatters light the mesh lets through, colour cannot mend the error.

use nonexp_core::step::step;
use nonexp_grid::{ChannelKind, SparseGrid};
use nonexp_simd::segment::Clip;
use nonexp_simd::sggx::projected_area;
use nonexp_simd::traverse::crossings;
use rayon::prelude::*;

use crate::error::Result;
use crate::mesh::{Mesh, RayCaster, DEFAULT_COLOUR};
use crate::visible_albedo::{tasks, ColourVotes, ExteriorLines};

/// Exterior lines per occupied voxel: as many as the voxelizer's default chords.
pub const LINES_PER_VOXEL: u64 = 64;

/// Votes the voxelization albedo counts for in a slot's fitted albedo (a vote is one line's
/// whole scattering).
pub const PRIOR_WEIGHT: f64 = 1.0;

const ALBEDO: [ChannelKind; 3] = [ChannelKind::AlbedoR, ChannelKind::AlbedoG, ChannelKind::AlbedoB];

/// What [`fit_albedo`] did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AppearanceReport {
    /// Exterior lines drawn, voting or not.
    pub lines: u64,
    /// Lines that hit the mesh and so voted.
    pub voting_lines: u64,
    /// Mean absolute change of the albedo over slots and channels.
    pub mean_change: f64,
}

/// [`fit_albedo`] with [`LINES_PER_VOXEL`] lines per occupied voxel, timed: what `nonexp fit`
/// runs after every fit unless told not to.
///
/// # Errors
/// As [`fit_albedo`].
pub fn refit(
    grid: &mut SparseGrid,
    mesh: &Mesh,
    caster: &RayCaster,
    seed: u64,
    exponential: bool,
) -> Result<(AppearanceReport, f64)> {
    let start = std::time::Instant::now();
    let lines = LINES_PER_VOXEL * u64::from(grid.occupied_voxels());
    let report = fit_albedo(grid, mesh, caster, lines, seed, exponential)?;
    Ok((report, start.elapsed().as_secs_f64()))
}

/// Replaces `grid`'s albedo by the colour-matched one (see the module's notes), marching
/// `lines` exterior lines with Beer-Lambert if `exponential`, else with the grid's modes. A
/// grid without albedo channels gets them.
///
/// # Errors
/// Only if the grid refuses the new channels, which valid albedos in [0, 1] never cause.
pub fn fit_albedo(
    grid: &mut SparseGrid,
    mesh: &Mesh,
    caster: &RayCaster,
    lines: u64,
    seed: u64,
    exponential: bool,
) -> Result<AppearanceReport> {
    let slots = grid.payload_slots() as usize;
    let around = ExteriorLines::around(grid);
    let lo = grid.origin().map(f64::from);
    let edge = f64::from(grid.resolution()) * f64::from(grid.voxel_size());
    let hi = lo.map(|c| c + edge);
    let view: &SparseGrid = grid;
    let (sigma, gamma, sggx) = (view.sigma_t(), view.gamma(), view.sggx());
    let (votes, voting) = tasks(lines)
        .fold(
            || (ColourVotes::new(slots), 0u64),
            |(mut acc, mut voting), (task, count)| {
                let mut r = ExteriorLines::task_rng(seed, task);
                let mut cs = Vec::new();
                for _ in 0..count {
                    let line = around.draw(&mut r);
                    let Some((t_hit, tri)) = line.first_hit(caster) else { continue };
                    let Clip::Inside { segment: seg, .. } = line.segment().clip_to_box(lo, hi)
                    else {
                        continue;
                    };
                    voting += 1;
                    let colour = mesh.colour_at(tri, line.at(t_hit));
                    cs.clear();
                    if crossings(view, &seg, &mut cs).is_err() {
                        continue;
                    }
                    let w = seg.direction().unwrap_or([0.0, 0.0, 1.0]);
                    let mut t = 1.0f32;
                    for c in &cs {
                        let area =
                            sggx.map_or(1.0, |m| projected_area(m.map(|ch| ch.at(c.slot)), w));
                        let sigma_dt = sigma.at(c.slot) * area * c.length;
                        let next = if exponential {
                            t * (-sigma_dt).exp()
                        } else {
                            step(t, sigma_dt, gamma.at(c.slot))
                        };
                        acc.add(c.slot, colour, f64::from(t - next));
                        t = next;
                        if t <= 0.0 {
                            break;
                        }
                    }
                }
                (acc, voting)
            },
        )
        .reduce(|| (ColourVotes::new(slots), 0), |a, b| (a.0.merge(b.0), a.1 + b.1));
    let prior: Vec<[f32; 3]> = (0..slots as u32)
        .map(|slot| ALBEDO.map(|k| grid.channel(k).map_or(DEFAULT_COLOUR[0], |c| c.at(slot))))
        .collect();
    let albedo = votes.mean_with_prior(&prior, PRIOR_WEIGHT);
    let change: f64 = albedo
        .iter()
        .zip(&prior)
        .map(|(a, p)| (0..3).map(|c| f64::from((a[c] - p[c]).abs())).sum::<f64>())
        .sum();
    for (c, kind) in ALBEDO.into_iter().enumerate() {
        let values: Vec<f32> = albedo.iter().map(|a| a[c]).collect();
        if grid.channel(kind).is_some() {
            grid.set_channel(kind, values)?;
        } else {
            grid.add_channel(kind, values)?;
        }
    }
    Ok(AppearanceReport {
        lines,
        voting_lines: voting,
        mean_change: change / (3 * slots.max(1)) as f64,
    })
}
