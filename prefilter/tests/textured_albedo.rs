//! The voxelizer's albedo follows a texture: a wall textured with red and blue stripes, read
//! from an OBJ, MTL and PNG, voxelized on the unit cube; each voxel's albedo is the
//! area-weighted mean of the linear colours over the part of the texture it covers.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use nonexp_grid::{ChannelKind, SparseGrid};
use nonexp_prefilter::mesh::{Mesh, RayCaster};
use nonexp_prefilter::voxelize::{self, AlbedoSource, Placement, VoxelizeOptions};

/// The texture's 16 columns (one row): `R` red `(255, 0, 0)`, `B` blue `(0, 0, 255)`, whose
/// sRGB decodings are exactly 1 and 0. Voxel columns are 4 texels wide, and every change of
/// colour is at least half a texel inside a voxel (texels 3|4, 7|8, 11|12 and 15|0 match), so
/// bilinear filtering's ramp across a change, antisymmetric about it, lies inside one voxel
/// and leaves the voxel's area mean as with a hard edge.
const COLUMNS: &[u8; 16] = b"RBBBBRRRRRRRRBBR";

/// The blue fraction of each voxel column, counted by hand from [`COLUMNS`]: texels 1-3 of
/// 0-3, texel 4 of 4-7, none of 8-11, texels 13-14 of 12-15.
const BLUE_FRACTION: [f64; 4] = [0.75, 0.25, 0.0, 0.5];

fn stripes_png() -> Vec<u8> {
    let mut bytes = Vec::new();
    let mut encoder = png::Encoder::new(&mut bytes, 16, 1);
    encoder.set_color(png::ColorType::Rgb);
    let mut writer = encoder.write_header().unwrap();
    let data: Vec<u8> =
        COLUMNS.iter().flat_map(|&c| if c == b'R' { [255, 0, 0] } else { [0, 0, 255] }).collect();
    writer.write_image_data(&data).unwrap();
    drop(writer);
    bytes
}

/// A wall at `z`, spanning `[-1, 2]^2` (beyond the unit cube on every side), with texture
/// coordinates `u = x` (one repetition per world unit, so per 4 voxels), `v = y`.
fn write_wall(dir: &std::path::Path, z: f64) -> std::path::PathBuf {
    std::fs::write(dir.join("stripes.png"), stripes_png()).unwrap();
    std::fs::write(dir.join("wall.mtl"), "newmtl stripes\nmap_Kd stripes.png\n").unwrap();
    let obj = format!(
        "mtllib wall.mtl\nv -1 -1 {z}\nv 2 -1 {z}\nv 2 2 {z}\nv -1 2 {z}\n\
         vt -1 -1\nvt 2 -1\nvt 2 2\nvt -1 2\nusemtl stripes\nf 1/1 2/2 3/3 4/4\n"
    );
    let path = dir.join("wall.obj");
    std::fs::write(&path, obj).unwrap();
    path
}

fn albedo(grid: &SparseGrid, i: u32, j: u32, k: u32) -> [f32; 3] {
    let slot = grid.slot(i, j, k).unwrap_or_else(|| panic!("({i},{j},{k}) empty"));
    let channel = |kind| {
        grid.extra_channels().iter().find(|(k, _)| *k == kind).map(|(_, c)| c.at(slot)).unwrap()
    };
    [channel(ChannelKind::AlbedoR), channel(ChannelKind::AlbedoG), channel(ChannelKind::AlbedoB)]
}

/// Each voxel's albedo is `(1 - f, 0, f)` for its column's blue fraction `f`: exactly where the
/// column is one colour, and within 0.04 elsewhere. The chords' hit points are uniform over the
/// wall's area in the voxel, so the estimate of `f` is a binomial mean of 4096 chords, standard
/// deviation at most `0.5 / 64 = 0.0078`: 0.04 is five of them.
#[test]
fn voxel_albedos_are_the_texture_area_means() {
    let n = 4;
    let placement = Placement { origin: [0.0; 3], voxel_size: 1.0 / n as f32, resolution: n };
    let dir = tempfile::tempdir().unwrap();
    let obj = write_wall(dir.path(), 2.5 / f64::from(n));
    let (mesh, notes) = Mesh::load_with_notes(&obj).unwrap();
    assert!(notes.is_empty(), "{notes:?}");
    let caster = RayCaster::new(&mesh).unwrap();
    let options = VoxelizeOptions {
        rays_per_voxel: 4096,
        seed: 11,
        sggx: false,
        split: false,
        albedo: AlbedoSource::Chords,
    };
    let grid = voxelize::voxelize(&mesh, &caster, &placement, &options, |_| {}).unwrap();
    assert_eq!(grid.occupied_voxels(), n * n);
    for j in 0..n {
        for (i, &f) in BLUE_FRACTION.iter().enumerate() {
            let a = albedo(&grid, i as u32, j, 2);
            let want = [1.0 - f, 0.0, f];
            assert_eq!(a[1], 0.0, "({i},{j}): {a:?}");
            if f == 0.0 {
                assert_eq!(a, [1.0, 0.0, 0.0], "({i},{j})");
            } else {
                let off = (0..3).map(|c| (f64::from(a[c]) - want[c]).abs()).fold(0.0, f64::max);
                assert!(off < 0.04, "({i},{j}): {a:?}, want {want:?}");
                assert!((a[0] + a[2] - 1.0).abs() < 1e-5, "({i},{j}): {a:?}");
            }
        }
    }
}
