//! End-to-end tests of `nonexp export`: the Mitsuba scene's `.vol` files decoded by hand against
//! the grid they came from, its XML parsed and its conventions looked up, the `.npy` files read
//! back through `nonexp import`, the warnings for what Mitsuba cannot express, the NanoVDB
//! file's header (its grids, checked against NanoVDB itself in grid/tests/nanovdb.rs), and the
//! refusals (bad grid, overwriting the input) with exit status 2.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;
use common::*;

use std::fs;
use std::path::{Path, PathBuf};

use nonexp_grid::{format, ChannelKind, SparseGrid};

const N: u32 = 4;

/// An asymmetric 4^3 grid placed at (1, -2, 0.5) with voxel size 0.25: sigma_t = 1 + i + 10 j
/// + 100 k where i + j + k is even (empty elsewhere), gamma as given, albedo (i, j, k) / 4.
fn grid(gamma: Option<f32>) -> SparseGrid {
    let n = N as usize;
    let mut sigma = vec![0.0f32; n * n * n];
    for k in 0..n {
        for j in 0..n {
            for i in 0..n {
                if (i + j + k) % 2 == 0 {
                    sigma[i + n * (j + n * k)] = (1 + i + 10 * j + 100 * k) as f32;
                }
            }
        }
    }
    let gamma = gamma.map(|g| vec![g; n * n * n]);
    let mut grid = SparseGrid::from_dense(N, &sigma, gamma.as_deref())
        .unwrap()
        .with_placement([1.0, -2.0, 0.5], 0.25)
        .unwrap();
    let coords = grid.occupied_coordinates();
    for (c, kind) in
        [ChannelKind::AlbedoR, ChannelKind::AlbedoG, ChannelKind::AlbedoB].into_iter().enumerate()
    {
        grid.add_channel(kind, coords.iter().map(|v| v[c] as f32 / 4.0).collect()).unwrap();
    }
    grid
}

fn save(dir: &Path, grid: &SparseGrid) -> PathBuf {
    let path = dir.join("grid.nxg");
    format::save(grid, &path).unwrap();
    path
}

fn le_i32(b: &[u8], at: usize) -> i32 {
    i32::from_le_bytes(b[at..at + 4].try_into().unwrap())
}

fn le_f32(b: &[u8], at: usize) -> f32 {
    f32::from_le_bytes(b[at..at + 4].try_into().unwrap())
}

/// A `.vol` file's header fields and data, decoded by hand: (dims, channels, bbox, values).
fn decode_vol(path: &Path) -> ([i32; 3], i32, [f32; 6], Vec<f32>) {
    let b = fs::read(path).unwrap();
    assert_eq!(&b[..4], b"VOL\x03", "{}", path.display());
    assert_eq!(le_i32(&b, 4), 1, "float32 encoding");
    let dims = [le_i32(&b, 8), le_i32(&b, 12), le_i32(&b, 16)];
    let bbox: [f32; 6] = std::array::from_fn(|c| le_f32(&b, 24 + 4 * c));
    let values: Vec<f32> = (48..b.len()).step_by(4).map(|at| le_f32(&b, at)).collect();
    (dims, le_i32(&b, 20), bbox, values)
}

/// The `value` attribute of the child of `node` named `name` (`<float name="fov" value=.../>`).
fn property<'a>(node: roxmltree::Node<'a, '_>, name: &str) -> &'a str {
    node.children()
        .find(|c| c.attribute("name") == Some(name))
        .and_then(|c| c.attribute("value"))
        .unwrap_or_else(|| panic!("no property {name} in <{}>", node.tag_name().name()))
}

fn numbers(text: &str) -> Vec<f64> {
    text.split([',', ' ']).filter(|t| !t.is_empty()).map(|t| t.parse().unwrap()).collect()
}

#[test]
fn mitsuba_scene_holds_the_grid_and_the_conventions() {
    let dir = tempfile::tempdir().unwrap();
    let g = grid(None);
    let input = save(dir.path(), &g);
    let out = dir.path().join("new/mi");
    let o = run(&[
        "export",
        s(&input),
        "--mitsuba",
        s(&out),
        "--eye=3,1,-4",
        "--target",
        "1.5,-1.5,1",
        "--fov",
        "30",
        "--res",
        "64x48",
        "--spp",
        "8",
        "--seed",
        "7",
        "--max-depth",
        "3",
        "--sun=0,-1,0",
        "--sun-irradiance",
        "2,1,0.5",
        "--env",
        "0.1,0.2,0.3",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).is_empty(), "an exponential isotropic grid needs no warning");
    for f in ["sigma_t.vol", "albedo.vol", "scene.xml"] {
        assert!(stdout(&o).contains(s(&out.join(f))), "{f} not reported: {}", stdout(&o));
    }

    // sigma_t.vol: 4^3, one channel, the grid's box, data[(z * 4 + y) * 4 + x].
    let bbox = [1.0, -2.0, 0.5, 2.0, -1.0, 1.5];
    let (dims, channels, file_bbox, sigma) = decode_vol(&out.join("sigma_t.vol"));
    assert_eq!((dims, channels, file_bbox), ([4, 4, 4], 1, bbox));
    let albedo = decode_vol(&out.join("albedo.vol"));
    assert_eq!((albedo.0, albedo.1, albedo.2), ([4, 4, 4], 3, bbox));
    for k in 0..N {
        for j in 0..N {
            for i in 0..N {
                let at = (i + N * (j + N * k)) as usize;
                assert_eq!(sigma[at], g.voxel(i, j, k).0, "sigma_t at {i} {j} {k}");
                // The grid's albedo where occupied, the renderer's default (0.75) elsewhere.
                let want = match g.slot(i, j, k) {
                    Some(_) => [i, j, k].map(|c| c as f32 / 4.0),
                    None => [0.75; 3],
                };
                assert_eq!(albedo.3[3 * at..3 * at + 3], want, "albedo at {i} {j} {k}");
            }
        }
    }

    let text = fs::read_to_string(out.join("scene.xml")).unwrap();
    let doc = roxmltree::Document::parse(&text).unwrap();
    let scene = doc.root_element();
    assert_eq!((scene.tag_name().name(), scene.attribute("version")), ("scene", Some("3.0.0")));
    let child = |tag: &str, kind: &str| {
        scene
            .children()
            .find(|c| c.tag_name().name() == tag && c.attribute("type") == Some(kind))
            .unwrap_or_else(|| panic!("no <{tag} type={kind:?}> in\n{text}"))
    };
    let integrator = child("integrator", "volpath");
    assert_eq!((property(integrator, "max_depth"), property(integrator, "rr_depth")), ("3", "5"));
    let sensor = child("sensor", "perspective");
    assert_eq!((property(sensor, "fov_axis"), property(sensor, "fov")), ("y", "30"));
    let lookat = sensor.descendants().find(|n| n.has_tag_name("lookat")).unwrap();
    let look = |a: &str| numbers(lookat.attribute(a).unwrap());
    assert_eq!(
        (look("origin"), look("target"), look("up")),
        (vec![3.0, 1.0, -4.0], vec![1.5, -1.5, 1.0], vec![0.0, 1.0, 0.0])
    );
    let sampler = sensor.children().find(|n| n.attribute("type") == Some("independent")).unwrap();
    assert_eq!((property(sampler, "sample_count"), property(sampler, "seed")), ("8", "7"));
    let film = sensor.children().find(|n| n.attribute("type") == Some("hdrfilm")).unwrap();
    assert_eq!((property(film, "width"), property(film, "height")), ("64", "48"));
    assert!(film
        .children()
        .any(|n| n.has_tag_name("rfilter") && n.attribute("type") == Some("box")));
    let sun = child("emitter", "directional");
    assert_eq!(
        (property(sun, "direction"), property(sun, "irradiance")),
        ("0, -1, 0", "2, 1, 0.5")
    );
    assert_eq!(property(child("emitter", "constant"), "radiance"), "0.1, 0.2, 0.3");

    // The medium: both volumes nearest-neighbour, mapped from the unit cube onto the box.
    let medium = child("medium", "heterogeneous");
    let id = medium.attribute("id").unwrap();
    let volumes: Vec<_> = medium.children().filter(|n| n.has_tag_name("volume")).collect();
    assert_eq!(volumes.len(), 2);
    for (v, (name, file)) in
        volumes.iter().zip([("sigma_t", "sigma_t.vol"), ("albedo", "albedo.vol")])
    {
        assert_eq!((v.attribute("type"), v.attribute("name")), (Some("gridvolume"), Some(name)));
        assert_eq!((property(*v, "filename"), property(*v, "filter_type")), (file, "nearest"));
        let m = v.descendants().find(|n| n.has_tag_name("matrix")).unwrap();
        let unit_to_box = [1.0, 0.0, 0.0, 1.0, 0.0, 1.0, 0.0, -2.0, 0.0, 0.0, 1.0, 0.5];
        assert_eq!(numbers(m.attribute("value").unwrap())[..12], unit_to_box);
    }
    assert_eq!(property(medium, "scale"), "1");
    assert!(medium
        .children()
        .any(|n| n.has_tag_name("phase") && n.attribute("type") == Some("isotropic")));
    // The cube ([-1, 1]^3) onto the box, a null BSDF, the medium inside.
    let cube = child("shape", "cube");
    let m = cube.descendants().find(|n| n.has_tag_name("matrix")).unwrap();
    let half_box = [0.5, 0.0, 0.0, 1.5, 0.0, 0.5, 0.0, -1.5, 0.0, 0.0, 0.5, 1.0];
    assert_eq!(numbers(m.attribute("value").unwrap())[..12], half_box);
    assert!(cube.children().any(|n| n.has_tag_name("bsdf") && n.attribute("type") == Some("null")));
    let interior = cube.children().find(|n| n.attribute("name") == Some("interior")).unwrap();
    assert_eq!((interior.tag_name().name(), interior.attribute("id")), ("ref", Some(id)));
}

#[test]
fn default_scene_looks_at_the_grid_and_warns_about_gamma() {
    let dir = tempfile::tempdir().unwrap();
    let input = save(dir.path(), &grid(Some(0.5)));
    let out = dir.path().join("mi");
    let o = run(&["export", s(&input), "--mitsuba", s(&out)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(err.starts_with("warning: ") && err.contains("gamma is 0.5 everywhere"), "{err}");
    let text = fs::read_to_string(out.join("scene.xml")).unwrap();
    let doc = roxmltree::Document::parse(&text).unwrap();
    let lookat = doc.descendants().find(|n| n.has_tag_name("lookat")).unwrap();
    assert_eq!(numbers(lookat.attribute("target").unwrap()), [1.5, -1.5, 1.0]);
    for (needle, why) in [
        ("name=\"fov_axis\" value=\"y\"", "vertical field of view"),
        ("name=\"max_depth\" value=\"-1\"", "default max depth"),
        ("name=\"sample_count\" value=\"16\"", "default spp"),
        ("name=\"direction\" value=\"-0.3, -1, 0.8\"", "default sun"),
        ("name=\"irradiance\" value=\"3, 3, 3\"", "default irradiance"),
        ("name=\"radiance\" value=\"0.3, 0.3, 0.3\"", "default environment"),
        ("gamma is 0.5 everywhere", "the warning, as a comment"),
    ] {
        assert!(text.contains(needle), "{why}: {needle} not in\n{text}");
    }
}

#[test]
fn npy_files_read_back_into_the_grid() {
    let dir = tempfile::tempdir().unwrap();
    let g = grid(Some(0.25));
    let input = save(dir.path(), &g);
    let out = dir.path().join("npy");
    let o = run(&["export", s(&input), "--npy", s(&out)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let mut names: Vec<String> = fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    names.sort();
    assert_eq!(names, ["albedo_b.npy", "albedo_g.npy", "albedo_r.npy", "gamma.npy", "sigma_t.npy"]);
    // By hand: a version 1.0 header, float32 (4, 4, 4), data aligned to 64 bytes, x fastest.
    let b = fs::read(out.join("albedo_g.npy")).unwrap();
    let header_len = u16::from_le_bytes([b[8], b[9]]) as usize;
    let header = std::str::from_utf8(&b[10..10 + header_len]).unwrap();
    assert!(header.contains("'descr': '<f4'") && header.contains("'shape': (4, 4, 4)"), "{header}");
    assert_eq!((10 + header_len) % 64, 0);
    for k in 0..N {
        for j in 0..N {
            for i in 0..N {
                let v = le_f32(&b, 10 + header_len + 4 * (i + N * (j + N * k)) as usize);
                let want = if g.slot(i, j, k).is_some() { j as f32 / 4.0 } else { 0.0 };
                assert_eq!(v, want, "albedo_g at {i} {j} {k}");
            }
        }
    }
    let back = dir.path().join("back.nxg");
    let sigma = out.join("sigma_t.npy");
    let o = run(&["import", s(&sigma), "--gamma", s(&out.join("gamma.npy")), "-o", s(&back)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let back = format::load(&back).unwrap();
    assert_eq!((back.sigma_t(), back.gamma()), (g.sigma_t(), g.gamma()));
    assert_eq!(back.occupied_coordinates(), g.occupied_coordinates());
}

#[test]
fn refusals_exit_with_status_2() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let bad = d.join("bad.nxg");
    fs::write(&bad, b"not a grid").unwrap();
    let o = run(&["export", s(&bad), "--mitsuba", s(&d.join("mi"))]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains(s(&bad)), "{}", stderr(&o));
    // An input that is one of the files export would write.
    let g = grid(None);
    let inside = d.join("mi/sigma_t.vol");
    fs::create_dir_all(inside.parent().unwrap()).unwrap();
    nonexp_grid::dense::vol::save_vol(&g, &inside).unwrap();
    let before = fs::read(&inside).unwrap();
    let o = run(&["export", s(&inside), "--mitsuba", s(&d.join("mi"))]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("refusing to overwrite the input file"), "{}", stderr(&o));
    assert_eq!(fs::read(&inside).unwrap(), before);
    assert_eq!(fs::read_dir(d.join("mi")).unwrap().count(), 1, "nothing else was written");
    let input = save(d, &g);
    let x = d.join("x");
    for args in [
        vec!["export", s(&input)],
        vec!["export", s(&input), "--mitsuba", s(&x), "--fov", "180"],
        vec!["export", s(&input), "--mitsuba", s(&x), "--sun", "0,0,0"],
        vec!["export", s(&input), "--mitsuba", s(&x), "--env=-1,0,0"],
        vec!["export", s(&input), "--mitsuba", s(&x), "--res", "0x5"],
    ] {
        let o = run(&args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
    }
    assert!(!x.exists(), "a refused export writes nothing");
}

/// The grid names in a NanoVDB file's header: 16 bytes (magic, version, count, codec), then per
/// grid a 176-byte record whose name length is at byte 136, followed by the name.
fn nvdb_names(b: &[u8]) -> Vec<String> {
    let mut at = 16;
    (0..u16::from_le_bytes([b[12], b[13]]))
        .map(|_| {
            let len = u32::from_le_bytes(b[at + 136..at + 140].try_into().unwrap()) as usize;
            let name = String::from_utf8(b[at + 176..at + 175 + len].to_vec()).unwrap();
            at += 176 + len;
            name
        })
        .collect()
}

#[test]
fn nanovdb_file_holds_the_grids() {
    let dir = tempfile::tempdir().unwrap();
    let input = save(dir.path(), &grid(Some(0.25)));
    let out = dir.path().join("new/dir/out.nvdb");
    let npy = dir.path().join("npy");
    let o = run(&["export", s(&input), "--nanovdb", s(&out), "--npy", s(&npy)]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).is_empty(), "no SGGX, nothing to warn about: {}", stderr(&o));
    let wrote = format!("wrote  {} (sigma_t, gamma, albedo)", out.display());
    assert!(stdout(&o).contains(&wrote), "{}", stdout(&o));
    let b = fs::read(&out).unwrap();
    assert_eq!(&b[..8], b"NanoVDB0", "the NanoVDB magic");
    assert_eq!(u32::from_le_bytes(b[8..12].try_into().unwrap()) >> 21, 32, "NanoVDB 32.x");
    assert_eq!(nvdb_names(&b), ["sigma_t", "gamma", "albedo"]);
    assert!(npy.join("sigma_t.npy").is_file(), "--npy in the same run");

    // Exponential, no albedo: sigma_t alone.
    let exp = SparseGrid::from_dense(2, &[1.0; 8], None).unwrap();
    fs::create_dir(dir.path().join("exp")).unwrap();
    let input = save(&dir.path().join("exp"), &exp);
    let out = dir.path().join("exp.nvdb");
    let o = run(&["export", s(&input), "--nanovdb", s(&out)]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(nvdb_names(&fs::read(&out).unwrap()), ["sigma_t"]);
}

#[test]
fn nanovdb_drops_sggx_with_a_warning() {
    let dir = tempfile::tempdir().unwrap();
    let mut g = grid(None);
    let count = g.occupied_voxels() as usize;
    for kind in nonexp_grid::SGGX_CHANNELS {
        g.add_channel(kind, vec![1.0 / 3.0; count]).unwrap();
    }
    let input = save(dir.path(), &g);
    let out = dir.path().join("out.nvdb");
    let o = run(&["export", s(&input), "--nanovdb", s(&out)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(err.starts_with(&format!("warning: {}: the SGGX channels", input.display())), "{err}");
    assert_eq!(nvdb_names(&fs::read(&out).unwrap()), ["sigma_t", "albedo"]);
    // What is left out of the file is what the renderer would use instead.
    assert_eq!([nonexp_grid::nanovdb::MISSING_ALBEDO; 3], nonexp_render::medium::DEFAULT_ALBEDO);
}

#[test]
fn nanovdb_refusals() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let input = save(d, &grid(None));
    let before = fs::read(&input).unwrap();
    // The output is a directory, or the input itself: usage errors, nothing written.
    for (out, message) in [
        (d.to_path_buf(), "is a directory, expected a file path (--nanovdb)"),
        (input.clone(), "refusing to overwrite the input file"),
    ] {
        let o = run(&["export", s(&input), "--nanovdb", s(&out)]);
        assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
        let err = stderr(&o);
        assert!(err.starts_with("error: ") && err.contains(message), "{err}");
        assert!(err.contains(s(&out)), "the message names the path: {err}");
    }
    assert_eq!(fs::read(&input).unwrap(), before);
    // A bad grid: status 2, the message names it.
    let bad = d.join("bad.nxg");
    fs::write(&bad, b"not a grid").unwrap();
    let o = run(&["export", s(&bad), "--nanovdb", s(&d.join("bad.nvdb"))]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).starts_with("error: ") && stderr(&o).contains(s(&bad)), "{}", stderr(&o));
    assert!(!d.join("bad.nvdb").exists());
    // An output that cannot be written (its directory would be inside a file): status 1.
    let file = d.join("plain.txt");
    fs::write(&file, b"x").unwrap();
    let out = file.join("out.nvdb");
    let o = run(&["export", s(&input), "--nanovdb", s(&out)]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).starts_with("error: "), "{}", stderr(&o));
}

/// `--vdb`: an OpenVDB file that `import` reads back to the same voxels, values and world
/// placement (our reader on our writer; OpenVDB's own reading of these files is the ignored
/// `openvdb_reads_the_vdb_files_we_write` test in grid/tests/nanovdb.rs).
#[test]
fn vdb_file_reads_back() {
    let dir = tempfile::tempdir().unwrap();
    let g = grid(Some(0.25)).with_placement([1.5, -2.0, 0.25], 0.125).unwrap();
    let input = save(dir.path(), &g);
    let out = dir.path().join("sub/out.vdb");
    let o = run(&["export", s(&input), "--vdb", s(&out)]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stdout(&o).contains("(density, gamma, albedo)"), "{}", stdout(&o));
    let back = dir.path().join("back.nxg");
    let o = run(&["import", s(&out), "--gamma-grid", "gamma", "-o", s(&back)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let r = nonexp_grid::format::load(&back).unwrap();
    assert_eq!(r.occupied_voxels(), g.occupied_voxels());
    assert_eq!(r.voxel_size(), g.voxel_size());
    let shift: Vec<f32> =
        (0..3).map(|a| (r.origin()[a] - g.origin()[a]) / g.voxel_size()).collect();
    let shift: Vec<u32> = shift.iter().map(|d| d.round() as u32).collect();
    for (a, &d) in shift.iter().enumerate() {
        let placed = r.origin()[a] - g.origin()[a] - d as f32 * g.voxel_size();
        assert!(placed.abs() < 1e-6, "axis {a}: the same world box");
    }
    for [i, j, k] in g.occupied_coordinates() {
        let there = r.voxel(i - shift[0], j - shift[1], k - shift[2]);
        assert_eq!(there, g.voxel(i, j, k), "voxel ({i}, {j}, {k})");
    }
}
