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

/// The unit square at height `z`, with texture coordinates `u = x`, `v = y`: the texture once
/// across it, 4 voxels of 4 texels.
fn write_wall(dir: &std::path::Path, z: f64) -> std::path::PathBuf {
    std::fs::write(dir.join("stripes.png"), stripes_png()).unwrap();
    std::fs::write(dir.join("wall.mtl"), "newmtl stripes\nmap_Kd stripes.png\n").unwrap();
    let obj = format!(
        "mtllib wall.mtl\nv 0 0 {z}\nv 1 0 {z}\nv 1 1 {z}\nv 0 1 {z}\n\
         vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nusemtl stripes\nf 1/1 2/2 3/3 4/4\n"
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
/// column is one colour, and within 0.04 elsewhere. The grid has voxels of side 1/4 from -1/4
/// to 5/4, so the square's voxels are `1..=4` on x and y, in layer `k = 2`. The voxelizer's
/// albedo (`--albedo visible`, the default) is the mean colour of the first hits of lines from
/// outside the grid, uniform over lines, which cross a plane uniformly over its area (Crofton):
/// its expectation is the area mean. A voxel's square (area 1/16) is hit by a fraction
/// `(1/16) / (2 pi R^2)` of the lines, `R = 1.30` the radius of the sphere around the grid:
/// at 65536 lines per occupied voxel (16 or more of them), over 6000 hits, so the estimate of
/// `f` has a standard deviation under `0.5 / sqrt(6000) = 0.0065`, and the chords' mean, worth
/// 2 hits as a prior, moves it by under 0.001. (The chords of `--albedo chords` start at
/// uniform points inside the voxel, so they weight its area by the chord length through each
/// point, most at the voxel's centre: not the area mean.)
#[test]
fn voxel_albedos_are_the_texture_area_means() {
    let placement = Placement { origin: [-0.25, -0.25, 0.0], voxel_size: 0.25, resolution: 6 };
    let dir = tempfile::tempdir().unwrap();
    let obj = write_wall(dir.path(), 2.5 * 0.25);
    let (mesh, notes) = Mesh::load_with_notes(&obj).unwrap();
    assert!(notes.is_empty(), "{notes:?}");
    let caster = RayCaster::new(&mesh).unwrap();
    let options = VoxelizeOptions {
        rays_per_voxel: 65536,
        seed: 11,
        sggx: false,
        split: false,
        albedo: AlbedoSource::Visible,
    };
    let grid = voxelize::voxelize(&mesh, &caster, &placement, &options, |_| {}).unwrap();
    assert!(grid.occupied_voxels() >= 16);
    for j in 1..=4 {
        for (i, &f) in (1..=4).zip(&BLUE_FRACTION) {
            let a = albedo(&grid, i, j, 2);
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
