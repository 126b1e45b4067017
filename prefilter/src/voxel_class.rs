//! Voxel classes by the spread of the surface normals inside a voxel: where one
//! `(sigma_t, gamma, SGGX)` per voxel can match the mesh and where it cannot.
//!
//! The voxelizer stores each voxel's second moment of the normals its chords hit, `S = E[n n^T]`
//! (trace 1, the SGGX matrix). Its eigenvalues `l1 >= l2 >= l3` (summing to 1) say how the
//! normals spread:
//! - **one normal** (`l1 >= 0.9`): a flat or gently curved piece of surface. A segment's
//!   transmittance through it depends on which side of one plane it ends, which a linear mode
//!   can represent.
//! - **mixed normals** (otherwise, with `l3 < 0.1`): the normals spread within a plane, as at
//!   the edge of a box, a crease, or the reveal of a window opening, where two or more faces
//!   meet along a line. A single-lobe voxel cannot tell which face a segment ended on.
//! - **aggregate** (`l3 >= 0.1`): normals in every direction, as in foliage. A three-face corner
//!   (`l = 1/3` each) falls here too: `S` alone cannot tell it from foliage.
//!
//! - **grazed**: no chord of the voxelizer hit the surface (it clips a corner of the voxel), so
//!   the voxel has no normals and keeps the isotropic matrix, exactly `diag(1/3, 1/3, 1/3)`.

/// The SGGX matrix of a voxel no chord hit (it only grazes a triangle): isotropic, what the
/// voxelizer stores for it and what marks the class [`VoxelClass::Grazed`].
pub const ISOTROPIC_SGGX: [f32; 6] = [1.0 / 3.0, 1.0 / 3.0, 1.0 / 3.0, 0.0, 0.0, 0.0];

/// The smallest largest eigenvalue of a one-normal voxel: at most a tenth of the normals'
/// second moment off its main direction.
pub const ONE_NORMAL_MIN: f64 = 0.9;
/// The smallest least eigenvalue of an aggregate voxel: a tenth of the second moment out of any
/// one plane.
pub const AGGREGATE_MIN: f64 = 0.1;

/// How the normals inside a voxel spread; see the module docs for the definition.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum VoxelClass {
    /// `l1 >= 0.9`: one face, which a single lobe and a linear mode can represent.
    OneNormal,
    /// `l3 < 0.1` but not one normal: faces meeting along a line, the voxels a split cuts.
    MixedNormals,
    /// `l3 >= 0.1`: normals in every direction, as in foliage or at a three-face corner; also
    /// any matrix that is not positive and finite.
    Aggregate,
    /// No chord hit: the matrix is exactly [`ISOTROPIC_SGGX`] and says nothing of the surface.
    Grazed,
}

impl VoxelClass {
    /// Every class, in the order reports list them.
    pub const ALL: [VoxelClass; VoxelClass::COUNT] = [
        VoxelClass::OneNormal,
        VoxelClass::MixedNormals,
        VoxelClass::Aggregate,
        VoxelClass::Grazed,
    ];
    /// Number of classes: the length of per-class tables such as [`VoxelClass::ALL`].
    pub const COUNT: usize = 4;

    /// The class of a voxel whose SGGX matrix is `s` (`xx, yy, zz, xy, xz, yz`, any positive
    /// trace; a matrix that is not positive or not finite counts as aggregate).
    #[must_use]
    pub fn of(s: [f32; 6]) -> VoxelClass {
        if s == ISOTROPIC_SGGX {
            return VoxelClass::Grazed;
        }
        let [l1, _, l3] = eigenvalues(s.map(f64::from));
        let trace = s.iter().take(3).map(|&v| f64::from(v)).sum::<f64>();
        if !(trace > 0.0 && trace.is_finite()) {
            return VoxelClass::Aggregate;
        }
        if l1 / trace >= ONE_NORMAL_MIN {
            VoxelClass::OneNormal
        } else if l3 / trace >= AGGREGATE_MIN {
            VoxelClass::Aggregate
        } else {
            VoxelClass::MixedNormals
        }
    }

    /// The class's name in reports (JSON keys, CSV columns).
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            VoxelClass::OneNormal => "one_normal",
            VoxelClass::MixedNormals => "mixed_normals",
            VoxelClass::Aggregate => "aggregate",
            VoxelClass::Grazed => "grazed",
        }
    }

    /// Position in [`VoxelClass::ALL`].
    #[must_use]
    pub fn index(self) -> usize {
        match self {
            VoxelClass::OneNormal => 0,
            VoxelClass::MixedNormals => 1,
            VoxelClass::Aggregate => 2,
            VoxelClass::Grazed => 3,
        }
    }
}

/// Eigenvalues of the symmetric matrix `xx, yy, zz, xy, xz, yz`, largest first, by the
/// trigonometric closed form (no iteration, so every voxel costs the same). Where two
/// eigenvalues coincide the `acos` near 1 costs half the digits: errors up to about
/// `sqrt(f64::EPSILON)` of the trace, far below what the class bounds resolve.
#[must_use]
pub fn eigenvalues(s: [f64; 6]) -> [f64; 3] {
    let [xx, yy, zz, xy, xz, yz] = s;
    let q = (xx + yy + zz) / 3.0;
    let off = xy * xy + xz * xz + yz * yz;
    let p2 = (xx - q).powi(2) + (yy - q).powi(2) + (zz - q).powi(2) + 2.0 * off;
    if p2.is_nan() || p2 <= 0.0 {
        return [q; 3];
    }
    let p = (p2 / 6.0).sqrt();
    let [a, b, c, d, e, f] = [(xx - q) / p, (yy - q) / p, (zz - q) / p, xy / p, xz / p, yz / p];
    let det = a * (b * c - f * f) - d * (d * c - f * e) + e * (d * f - b * e);
    let phi = (det / 2.0).clamp(-1.0, 1.0).acos() / 3.0;
    let largest = q + 2.0 * p * phi.cos();
    let smallest = q + 2.0 * p * (phi + 2.0 * core::f64::consts::FRAC_PI_3).cos();
    [largest, 3.0 * q - largest - smallest, smallest]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `sum w_i n_i n_i^T` for unit normals `n_i`, as the voxelizer accumulates it.
    fn moment(normals: &[([f64; 3], f64)]) -> [f32; 6] {
        let mut s = [0.0f64; 6];
        for &(n, w) in normals {
            let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
            let n = n.map(|c| c / len);
            let terms =
                [n[0] * n[0], n[1] * n[1], n[2] * n[2], n[0] * n[1], n[0] * n[2], n[1] * n[2]];
            for (acc, t) in s.iter_mut().zip(terms) {
                *acc += w * t;
            }
        }
        s.map(|v| v as f32)
    }

    #[test]
    fn eigenvalues_of_a_rotated_diagonal_matrix_are_its_diagonal() {
        // R diag(0.6, 0.3, 0.1) R^T with R a rotation by 30 degrees about z, then 45 about x:
        // the eigenvalues are the diagonal whatever the rotation.
        let (c1, s1) = (30f64.to_radians().cos(), 30f64.to_radians().sin());
        let (c2, s2) = (45f64.to_radians().cos(), 45f64.to_radians().sin());
        let rz = [[c1, -s1, 0.0], [s1, c1, 0.0], [0.0, 0.0, 1.0]];
        let rx = [[1.0, 0.0, 0.0], [0.0, c2, -s2], [0.0, s2, c2]];
        let mul = |a: [[f64; 3]; 3], b: [[f64; 3]; 3]| {
            let mut m = [[0.0; 3]; 3];
            for i in 0..3 {
                for j in 0..3 {
                    m[i][j] = (0..3).map(|k| a[i][k] * b[k][j]).sum();
                }
            }
            m
        };
        let r = mul(rx, rz);
        let d = [0.6, 0.3, 0.1];
        let mut a = [[0.0; 3]; 3];
        for i in 0..3 {
            for j in 0..3 {
                a[i][j] = (0..3).map(|k| r[i][k] * d[k] * r[j][k]).sum();
            }
        }
        let l = eigenvalues([a[0][0], a[1][1], a[2][2], a[0][1], a[0][2], a[1][2]]);
        for (got, want) in l.iter().zip(d) {
            assert!((got - want).abs() < 1e-14, "{l:?}");
        }
        assert_eq!(eigenvalues([0.25, 0.25, 0.25, 0.0, 0.0, 0.0]), [0.25; 3]);
        // A double eigenvalue (0, 0): within sqrt(eps) there, not a few ulp.
        let l = eigenvalues([0.0, 1.0, 0.0, 0.0, 0.0, 0.0]);
        assert!((l[0] - 1.0).abs() < 1e-15 && l[1].abs() < 1.5e-8 && l[2].abs() < 1.5e-8, "{l:?}");
    }

    #[test]
    fn flat_tilted_and_curved_surfaces_have_one_normal() {
        assert_eq!(VoxelClass::of(moment(&[([0.0, 0.0, 1.0], 1.0)])), VoxelClass::OneNormal);
        assert_eq!(VoxelClass::of(moment(&[([1.0, 2.0, 3.0], 1.0)])), VoxelClass::OneNormal);
        // Normals within about 10 degrees of each other.
        let bent = [([0.0, 0.17, 1.0], 1.0), ([0.0, -0.17, 1.0], 1.0), ([0.17, 0.0, 1.0], 1.0)];
        assert_eq!(VoxelClass::of(moment(&bent)), VoxelClass::OneNormal);
    }

    #[test]
    fn edges_and_creases_have_mixed_normals() {
        // A box edge, half of the hits on each face.
        let edge = [([1.0, 0.0, 0.0], 0.5), ([0.0, 1.0, 0.0], 0.5)];
        assert_eq!(VoxelClass::of(moment(&edge)), VoxelClass::MixedNormals);
        // A wall with a fifth of the hits on a window's reveal.
        let reveal = [([1.0, 0.0, 0.0], 0.8), ([0.0, 0.0, 1.0], 0.2)];
        assert_eq!(VoxelClass::of(moment(&reveal)), VoxelClass::MixedNormals);
        // Just past the one-normal bound: l1 = 0.89.
        let near = [([1.0, 0.0, 0.0], 0.89), ([0.0, 1.0, 0.0], 0.11)];
        assert_eq!(VoxelClass::of(moment(&near)), VoxelClass::MixedNormals);
        let inside = [([1.0, 0.0, 0.0], 0.91), ([0.0, 1.0, 0.0], 0.09)];
        assert_eq!(VoxelClass::of(moment(&inside)), VoxelClass::OneNormal);
    }

    #[test]
    fn foliage_and_corners_are_aggregate_and_unhit_voxels_grazed() {
        let corner = [([1.0, 0.0, 0.0], 1.0), ([0.0, 1.0, 0.0], 1.0), ([0.0, 0.0, 1.0], 1.0)];
        assert_eq!(VoxelClass::of(moment(&corner)), VoxelClass::Aggregate);
        assert_eq!(VoxelClass::of(ISOTROPIC_SGGX), VoxelClass::Grazed);
        let leaves = [([1.0, 0.2, 0.3], 1.0), ([-0.3, 1.0, 0.5], 1.0), ([0.4, -0.6, 1.0], 1.0)];
        assert_eq!(VoxelClass::of(moment(&leaves)), VoxelClass::Aggregate);
        // Out of a plane by just over and under the bound: l3 = 0.12 and 0.08.
        let over = [([1.0, 0.0, 0.0], 0.5), ([0.0, 1.0, 0.0], 0.38), ([0.0, 0.0, 1.0], 0.12)];
        assert_eq!(VoxelClass::of(moment(&over)), VoxelClass::Aggregate);
        let under = [([1.0, 0.0, 0.0], 0.5), ([0.0, 1.0, 0.0], 0.42), ([0.0, 0.0, 1.0], 0.08)];
        assert_eq!(VoxelClass::of(moment(&under)), VoxelClass::MixedNormals);
        for bad in [[0.0; 6], [f32::NAN; 6], [-1.0, -1.0, -1.0, 0.0, 0.0, 0.0]] {
            assert_eq!(VoxelClass::of(bad), VoxelClass::Aggregate);
        }
    }
}
