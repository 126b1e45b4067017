//! Where to cut a mixed-normal voxel in two ([`nonexp_grid::split`]): from the points and
//! normals the voxelizer's chords hit.
//!
//! A mixed-normal voxel holds two or more faces meeting along a line (an edge, a crease, a
//! window reveal). Its hits fall into groups by normal; a plane between the groups' hit points
//! leaves each part of the voxel with one face, which one `(sigma_t, gamma, S)` represents
//! well. The groups come from two-means on the normals' axes (a normal and its opposite are one
//! group, as in `S = E[n n^T]`); the plane's normal is the direction from one group's centroid
//! to the other's, and its offset the threshold along that direction that misplaces the fewest
//! hits. Each part then takes the normals of the hits on its side of the plane.

use nonexp_grid::SplitPlane;

/// One chord's first hit inside a voxel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// Position in the voxel's own index coordinates (`[0, 1]^3`).
    pub point: [f64; 3],
    /// Unit normal of the triangle hit.
    pub normal: [f64; 3],
}

/// A voxel's cut: the plane, and per part (first: `side <= 0`) the second moment of the normals
/// of the hits on that side (`xx, yy, zz, xy, xz, yz`, trace 1).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VoxelSplit {
    /// The cut, in the voxel's own `[0, 1]^3` coordinates.
    pub plane: SplitPlane,
    /// Each part's normal moments, first the part with `side <= 0`: the SGGX matrices of the
    /// two payload slots.
    pub moments: [[f64; 6]; 2],
}

/// Fewest hits a group needs for the voxel to be cut: a face seen by one chord is not a face
/// the fit can learn.
pub const MIN_GROUP_HITS: usize = 3;
/// Two-means rounds: the assignment of a few dozen hits settles within two or three.
const ROUNDS: usize = 8;

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn unit(a: [f64; 3]) -> Option<[f64; 3]> {
    let l = dot(a, a).sqrt();
    (l > 1e-12 && l.is_finite()).then(|| a.map(|c| c / l))
}

/// The second moment of the normals, trace 1 (`None` without normals).
fn moment(normals: impl Iterator<Item = [f64; 3]>) -> Option<[f64; 6]> {
    let mut m = [0.0f64; 6];
    for n in normals {
        for (acc, v) in m.iter_mut().zip([
            n[0] * n[0],
            n[1] * n[1],
            n[2] * n[2],
            n[0] * n[1],
            n[0] * n[2],
            n[1] * n[2],
        ]) {
            *acc += v;
        }
    }
    let trace = m[0] + m[1] + m[2];
    (trace > 0.0).then(|| m.map(|v| v / trace))
}

/// Groups the hits by normal axis: `true` for the second group.
fn two_means(hits: &[Hit]) -> Option<Vec<bool>> {
    let first = hits.first()?.normal;
    // The second centre starts at the normal least aligned with the first.
    let mut centres = [
        first,
        hits.iter()
            .map(|h| h.normal)
            .min_by(|a, b| dot(*a, first).abs().total_cmp(&dot(*b, first).abs()))?,
    ];
    let mut labels = vec![false; hits.len()];
    for _ in 0..ROUNDS {
        let mut changed = false;
        for (label, h) in labels.iter_mut().zip(hits) {
            let second = dot(h.normal, centres[1]).abs() > dot(h.normal, centres[0]).abs();
            changed |= second != *label;
            *label = second;
        }
        for (g, centre) in centres.iter_mut().enumerate() {
            let mut sum = [0.0f64; 3];
            for (h, _) in hits.iter().zip(&labels).filter(|(_, &l)| l == (g == 1)) {
                let sign = if dot(h.normal, *centre) < 0.0 { -1.0 } else { 1.0 };
                for (acc, n) in sum.iter_mut().zip(h.normal) {
                    *acc += sign * n;
                }
            }
            if let Some(u) = unit(sum) {
                *centre = u;
            }
        }
        if !changed {
            break;
        }
    }
    Some(labels)
}

/// The cut of a voxel with these hits, `None` when its hits do not form two groups of at least
/// [`MIN_GROUP_HITS`] apart in space.
#[must_use]
pub fn choose(hits: &[Hit]) -> Option<VoxelSplit> {
    let labels = two_means(hits)?;
    let count = |g: bool| labels.iter().filter(|&&l| l == g).count();
    if count(false) < MIN_GROUP_HITS || count(true) < MIN_GROUP_HITS {
        return None;
    }
    let centroid = |g: bool| {
        let mut c = [0.0f64; 3];
        for (h, _) in hits.iter().zip(&labels).filter(|(_, &l)| l == g) {
            for (acc, p) in c.iter_mut().zip(h.point) {
                *acc += p;
            }
        }
        c.map(|v| v / count(g) as f64)
    };
    let (a, b) = (centroid(false), centroid(true));
    let normal = unit([b[0] - a[0], b[1] - a[1], b[2] - a[2]])?;
    // The threshold along `normal` that misplaces the fewest hits: scan the sorted projections.
    let mut projected: Vec<(f64, bool)> =
        hits.iter().zip(&labels).map(|(h, &l)| (dot(normal, h.point), l)).collect();
    projected.sort_by(|x, y| x.0.total_cmp(&y.0));
    let (mut best, mut best_errors) = (0usize, usize::MAX);
    let mut first_below = 0usize; // hits of the first group at or below the cut
    for cut in 0..=projected.len() {
        if cut > 0 && !projected[cut - 1].1 {
            first_below += 1;
        }
        // Second-group hits below the cut plus first-group hits above it.
        let second_below = cut - first_below;
        let errors = second_below + (count(false) - first_below);
        if errors < best_errors {
            best_errors = errors;
            best = cut;
        }
    }
    let offset = match best {
        0 => projected.first()?.0 - 1e-3,
        k if k == projected.len() => return None,
        k => 0.5 * (projected[k - 1].0 + projected[k].0),
    };
    let plane = SplitPlane { normal: normal.map(|c| c as f32), offset: offset as f32 };
    let side = |h: &Hit| plane.side(h.point.map(|c| c as f32)) > 0.0;
    let moments = [
        moment(hits.iter().filter(|h| !side(h)).map(|h| h.normal))?,
        moment(hits.iter().filter(|h| side(h)).map(|h| h.normal))?,
    ];
    Some(VoxelSplit { plane, moments })
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    /// Hits on the two faces of an edge along z at `(x, y) = (0.5, 0.5)`: the face `x = 0.5`
    /// (normal x) for `y > 0.5`, the face `y = 0.5` (normal y) for `x > 0.5`.
    fn edge_hits() -> Vec<Hit> {
        let mut hits = Vec::new();
        for i in 0..8 {
            let t = 0.55 + 0.05 * f64::from(i);
            let z = 0.1 * f64::from(i) + 0.05;
            hits.push(Hit { point: [0.5, t, z], normal: [1.0, 0.0, 0.0] });
            hits.push(Hit { point: [t, 0.5, z], normal: [0.0, -1.0, 0.0] });
        }
        hits
    }

    #[test]
    fn an_edge_is_cut_between_its_faces() {
        let split = choose(&edge_hits()).unwrap();
        let on_x_face = [0.5f32, 0.9, 0.5];
        let on_y_face = [0.9f32, 0.5, 0.5];
        assert!(split.plane.side(on_x_face) * split.plane.side(on_y_face) < 0.0);
        // Each part holds one face, so one normal: trace 1 on its own axis.
        let x_part = usize::from(split.plane.side(on_x_face) > 0.0);
        assert!((split.moments[x_part][0] - 1.0).abs() < 1e-12);
        assert!((split.moments[1 - x_part][1] - 1.0).abs() < 1e-12);
    }

    #[test]
    fn a_plane_is_not_cut() {
        let hits: Vec<Hit> = (0..16)
            .map(|i| Hit { point: [0.3, 0.06 * f64::from(i), 0.5], normal: [1.0, 0.0, 0.0] })
            .collect();
        assert_eq!(choose(&hits), None);
    }

    #[test]
    fn a_face_seen_by_too_few_chords_is_not_cut() {
        let mut hits = edge_hits();
        hits.retain(|h| h.normal[0] == 1.0);
        hits.truncate(6);
        hits.push(Hit { point: [0.9, 0.5, 0.5], normal: [0.0, 1.0, 0.0] });
        hits.push(Hit { point: [0.8, 0.5, 0.5], normal: [0.0, 1.0, 0.0] });
        assert_eq!(choose(&hits), None);
        assert_eq!(choose(&[]), None);
    }
}
