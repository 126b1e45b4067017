//! The BVH over a mesh's triangles: a top-down binned surface-area-heuristic build whose cost
//! stays `O(n log n)` whatever the triangles are, converted to `obvhs`'s compressed 8-wide BVH
//! for its SIMD traversal.
//!
//! `obvhs`'s own builder (PLOC) merges pairs of neighbours in Morton order that choose each
//! other; when many boxes tie (coincident, nested or all at one point, as in a degenerate mesh)
//! the choices do not pair up and each pass merges a handful of nodes: `O(n^2)`, 16 s for 20k
//! coincident triangles. Top down, a split costs `O(m)` for `m` triangles whatever their boxes,
//! and the depth is bounded because a split too unbalanced to halve the work in a few levels is
//! replaced by the median.

use glam::Vec3A;
use obvhs::aabb::Aabb;
use obvhs::bvh2::node::Bvh2Node;
use obvhs::bvh2::Bvh2;
use obvhs::cwbvh::bvh2_to_cwbvh::bvh2_to_cwbvh;
use obvhs::cwbvh::CwBvh;
use obvhs::triangle::Triangle;
use obvhs::Boundable;

/// Bins of the surface-area heuristic along a node's widest centroid axis.
const BINS: usize = 16;
/// The smallest share of a node's triangles the smaller child keeps: a surface-area split that
/// cuts off less is replaced by the median, so the depth stays below
/// `log(n) / log(4 / 3)` (51 levels for 2M triangles; the 8-wide tree then stays well inside
/// `obvhs`'s traversal stack of 32).
const MIN_SHARE: usize = 4;
/// Subtrees with at least this many triangles are built on two threads.
const PARALLEL_FROM: usize = 4096;
/// Triangles per leaf of the 8-wide tree (`obvhs` allows at most 3).
const PRIMS_PER_LEAF: u32 = 3;

/// What the build of one subtree reads.
struct Input<'a> {
    bounds: &'a [Aabb],
    centroids: &'a [Vec3A],
    progress: &'a (dyn Fn(u64) + Sync),
}

/// The compressed BVH over `triangles`. `progress` is called with the number of triangles
/// whose subtree was just built, `triangles.len()` in all (in steps of a few thousand).
pub fn build(triangles: &[Triangle], progress: &(dyn Fn(u64) + Sync)) -> CwBvh {
    let bounds: Vec<Aabb> = triangles.iter().map(Boundable::aabb).collect();
    let centroids: Vec<Vec3A> = bounds.iter().map(Aabb::center).collect();
    let count = triangles.len();
    let mut order: Vec<u32> = (0..count as u32).collect();
    let mut nodes = vec![Bvh2Node::default(); (2 * count).saturating_sub(1)];
    let input = Input { bounds: &bounds, centroids: &centroids, progress };
    if let Some((root, descendants)) = nodes.split_first_mut() {
        *root = subtree(&input, &mut order, 0, descendants, 1);
    }
    if count < PARALLEL_FROM {
        progress(count as u64);
    }
    let bvh2 = Bvh2 { nodes, primitive_indices: order, ..Bvh2::default() };
    bvh2_to_cwbvh(&bvh2, PRIMS_PER_LEAF, true, false)
}

/// The node over the triangles `order` (at `first` in the full order); its descendants are
/// written to `below`, which starts at node index `below_start` and has room for exactly
/// `2 order.len() - 2` of them.
fn subtree(
    input: &Input,
    order: &mut [u32],
    first: usize,
    below: &mut [Bvh2Node],
    below_start: usize,
) -> Bvh2Node {
    let m = order.len();
    if m <= 1 {
        let aabb = order.first().and_then(|&t| input.bounds.get(t as usize)).copied();
        return Bvh2Node::new(aabb.unwrap_or(Aabb::INVALID), 1, first as u32);
    }
    let left_count = split(input, order);
    let (left_order, right_order) = order.split_at_mut(left_count);
    let (children, rest) = below.split_at_mut(2.min(below.len()));
    let (left_below, right_below) = rest.split_at_mut((2 * left_count - 2).min(rest.len()));
    let right_start = below_start + 2 * left_count;
    let mut left = move || subtree(input, left_order, first, left_below, below_start + 2);
    let mut right =
        move || subtree(input, right_order, first + left_count, right_below, right_start);
    let (l, r) = if m >= PARALLEL_FROM {
        let built = rayon::join(left, right);
        for part in [left_count, m - left_count].into_iter().filter(|&c| c < PARALLEL_FROM) {
            (input.progress)(part as u64);
        }
        built
    } else {
        (left(), right())
    };
    let aabb = l.aabb().union(r.aabb());
    for (slot, node) in children.iter_mut().zip([l, r]) {
        *slot = node;
    }
    Bvh2Node::new(aabb, 0, below_start as u32)
}

/// Reorders `order` (at least 2 triangles) into a left and a right part and returns the size of
/// the left one, which is in `1..order.len()`.
fn split(input: &Input, order: &mut [u32]) -> usize {
    let m = order.len();
    let centroid = |t: u32| input.centroids.get(t as usize).copied().unwrap_or(Vec3A::ZERO);
    let mut span = Aabb::empty();
    for &t in order.iter() {
        span.extend(centroid(t));
    }
    let extent = span.diagonal();
    let axis = (0..3).fold(0, |best, a| if extent[a] > extent[best] { a } else { best });
    if !(extent[axis] > 0.0 && extent[axis].is_finite()) {
        // Coincident centroids: no position separates them, and any halving is as good.
        return m / 2;
    }
    let bin = |t: u32| {
        let x = (centroid(t)[axis] - span.min[axis]) / extent[axis] * BINS as f32;
        (x as usize).min(BINS - 1)
    };
    let cut = sah_cut(input, order, &bin);
    let mut left = 0;
    for i in 0..m {
        if order.get(i).is_some_and(|&t| bin(t) < cut) {
            order.swap(i, left);
            left += 1;
        }
    }
    if left.min(m - left) * MIN_SHARE >= m {
        return left;
    }
    let key = |t: &u32| centroid(*t)[axis];
    order.select_nth_unstable_by(m / 2, |a, b| key(a).total_cmp(&key(b)));
    m / 2
}

/// The bin boundary (in `1..BINS`) of least surface-area cost `A_left n_left + A_right n_right`.
fn sah_cut(input: &Input, order: &[u32], bin: &impl Fn(u32) -> usize) -> usize {
    let mut counts = [0usize; BINS];
    let mut boxes = [Aabb::empty(); BINS];
    for &t in order {
        let b = bin(t);
        if let (Some(c), Some(bx), Some(tb)) =
            (counts.get_mut(b), boxes.get_mut(b), input.bounds.get(t as usize))
        {
            *c += 1;
            *bx = bx.union(tb);
        }
    }
    // Right-to-left sweep: the cost of everything from bin `i` on.
    let mut right_cost = [0.0f32; BINS];
    let (mut acc, mut n) = (Aabb::empty(), 0usize);
    for i in (1..BINS).rev() {
        acc = acc.union(&boxes[i]);
        n += counts[i];
        right_cost[i] = if n > 0 { acc.half_area() * n as f32 } else { f32::INFINITY };
    }
    let (mut acc, mut n) = (Aabb::empty(), 0usize);
    let mut best = (f32::INFINITY, BINS / 2);
    for i in 1..BINS {
        acc = acc.union(&boxes[i - 1]);
        n += counts[i - 1];
        let cost = if n > 0 { acc.half_area() * n as f32 + right_cost[i] } else { f32::INFINITY };
        if cost < best.0 {
            best = (cost, i);
        }
    }
    best.1
}

#[cfg(test)]
mod tests {
    use crate::{Mesh, RayCaster, DEFAULT_COLOUR};
    use nonexp_core::rng::SplitMix64;
    use obvhs::ray::Ray;
    use obvhs::triangle::Triangle;

    fn mesh(triangles: Vec<[[f32; 3]; 3]>) -> Mesh {
        let colours = vec![DEFAULT_COLOUR; triangles.len()];
        Mesh::untextured(triangles, colours)
    }

    /// Random triangles, copies of one triangle, nested triangles about one centroid, slivers
    /// at one point (plus two big triangles), and a fan around one corner.
    fn meshes(n: usize) -> Vec<(&'static str, Mesh)> {
        let mut rng = SplitMix64::new(5);
        let mut r = move |c: f32, s: f64| c + rng.uniform(-s, s) as f32;
        let big = [[0.0f32, 0.0, 0.0], [1.0, 0.0, 0.3], [0.0, 1.0, 1.0]];
        let centre: [f32; 3] = std::array::from_fn(|a| (big[0][a] + big[1][a] + big[2][a]) / 3.0);
        let random = (0..n)
            .map(|_| {
                let c = [r(0.5, 0.5), r(0.5, 0.5), r(0.5, 0.5)];
                std::array::from_fn(|_| c.map(|x| r(x, 0.05)))
            })
            .collect();
        let nested = (0..n)
            .map(|i| {
                let s = 1.0 - i as f32 / n as f32;
                big.map(|p| std::array::from_fn(|a| centre[a] + s * (p[a] - centre[a])))
            })
            .collect();
        let mut point: Vec<[[f32; 3]; 3]> =
            (0..n).map(|_| std::array::from_fn(|_| [0.5f32; 3].map(|x| r(x, 1e-4)))).collect();
        point.extend([big, [[1.0; 3], [0.0, 1.0, 1.0], [1.0, 0.0, 1.0]]]);
        let fan = (0..n)
            .map(|i| {
                let a = i as f32 / n as f32 * std::f32::consts::FRAC_PI_2;
                [[0.0; 3], [a.cos(), a.sin(), 0.0], [a.cos(), a.sin(), 1.0]]
            })
            .collect();
        vec![
            ("random", mesh(random)),
            ("coincident", mesh(vec![big; n])),
            ("nested", mesh(nested)),
            ("point", mesh(point)),
            ("fan", mesh(fan)),
        ]
    }

    /// The nearest hit by testing every triangle: what the BVH must find.
    fn brute_force(mesh: &Mesh, origin: [f32; 3], dir: [f32; 3]) -> Option<f32> {
        let ray = Ray::new(origin.into(), dir.into(), 0.0, 1.0);
        let v = |p: [f32; 3]| glam::Vec3A::from_array(p);
        mesh.triangles
            .iter()
            .map(|t| Triangle { v0: v(t[0]), v1: v(t[1]), v2: v(t[2]) }.intersect(&ray))
            .filter(|t| t.is_finite())
            .min_by(f32::total_cmp)
    }

    /// Above the parallel threshold, on every kind of degenerate input: every segment finds
    /// the nearest hit that testing all triangles finds, at the same distance.
    #[test]
    fn nearest_hits_match_testing_every_triangle() -> crate::error::TestResult {
        let mut rng = SplitMix64::new(11);
        for (name, mesh) in meshes(6000) {
            let caster = RayCaster::new(&mesh)?;
            for _ in 0..300 {
                let a: [f32; 3] = std::array::from_fn(|_| rng.uniform(-0.2, 1.2) as f32);
                let b: [f32; 3] = std::array::from_fn(|_| rng.uniform(-0.2, 1.2) as f32);
                let dir = std::array::from_fn(|i| b[i] - a[i]);
                let expected = brute_force(&mesh, a, dir);
                let found = caster.first_hit(a, dir, 1.0).map(|(t, _)| t);
                assert_eq!(found, expected, "{name}: segment {a:?} -> {b:?}");
                assert_eq!(caster.segment_blocked(a, b), expected.is_some(), "{name}");
            }
        }
        Ok(())
    }
}
