//! A grid as a Mitsuba 3 scene, with the conventions of this crate's renderer, so that
//! `mitsuba scene.xml` (or `mi.load_file`) renders what [`path::render`](crate::path::render)
//! renders, up to what Mitsuba cannot express.
//!
//! - The grid is a `cube` with a `null` BSDF (an index-matched boundary) over the grid's box,
//!   whose interior is a `heterogeneous` medium: `sigma_t` and `albedo` are `gridvolume`s with
//!   `filter_type="nearest"` read from `.vol` files ([`write_sigma_t`], [`write_albedo`]), each
//!   `to_world` mapping the volume's unit cube onto the box, `scale` 1, an `isotropic` phase.
//!   A `.vol` stores `data[((z * ny + y) * nx + x) * channels + c]` and Mitsuba's nearest
//!   lookup reads voxel `floor(p * n)` of the unit-cube point `p`: voxel `(i, j, k)` of the grid.
//! - The camera is a `perspective` sensor with `fov_axis="y"` (the field of view is vertical,
//!   as [`Camera::vfov_degrees`]; Mitsuba's default axis is x), a `lookat` transform, an
//!   `hdrfilm` with the render's reconstruction filter (`box` or `gaussian`) and the
//!   `independent` sampler.
//! - The sun is a `directional` emitter (`direction` is where the light travels, `irradiance`
//!   the irradiance on a surface facing it), the environment a `constant` one (`radiance`).
//! - The integrator is `volpath` with [`Settings::max_depth`] and [`Settings::rr_depth`].
//!
//! Mitsuba has Beer-Lambert transmittance only and no direction-dependent extinction, so the
//! grid's `gamma` and SGGX channels have no counterpart ([`unsupported`] says which apply).
//!
//! One rule of this crate's integrator has no counterpart either ([`RENDERER_DIFFERENCE`]):
//! after a scattering event in a grid the next rays start one voxel further on, where Mitsuba
//! starts them at the event. `tools/mitsuba_validate.py` measures what that changes.

use std::fmt::Write as _;
use std::io::{self, Write};
use std::path::{Path, PathBuf};

use nonexp_grid::atomic_file::write_with;
use nonexp_grid::dense::vol;
use nonexp_grid::{ChannelData, SparseGrid, SGGX_CHANNELS};
use nonexp_simd::camera::Camera;

use crate::lights::Lights;
use crate::medium::GridMedium;
use crate::path::{PixelFilter, Settings};

/// The file name of the extinction volume ([`write_sigma_t`]), relative to the scene's own
/// directory (Mitsuba resolves a scene's file names there).
pub const SIGMA_T_FILE: &str = "sigma_t.vol";
/// The file name of the albedo volume ([`write_albedo`]), relative to the scene's directory.
pub const ALBEDO_FILE: &str = "albedo.vol";
/// The file name of the scene itself ([`GridScene::to_xml`]), the one to hand to `mitsuba`.
pub const SCENE_FILE: &str = "scene.xml";
/// The files [`save`] writes.
pub const FILES: [&str; 3] = [SIGMA_T_FILE, ALBEDO_FILE, SCENE_FILE];

/// What the scene renders differently from `nonexp render --exp`, written into every scene.
pub const RENDERER_DIFFERENCE: &str = "nonexp render starts the rays leaving a scattering event \
one voxel further along (the paper's rule against light leaking through a voxel-thick surface); \
Mitsuba starts them at the event, so its grid images are darker where voxels shadow themselves; \
nonexp render --scatter-offset 0 follows Mitsuba's rule.";

/// A Mitsuba 3 scene of a grid's medium: everything but the volume data.
#[derive(Clone, Debug, PartialEq)]
pub struct GridScene {
    /// The grid's box, `(min, max)` ([`GridMedium::bounds`]).
    pub bounds: ([f64; 3], [f64; 3]),
    /// The view, written as a `perspective` sensor with `fov_axis="y"` and a `lookat`.
    pub camera: Camera,
    /// The sun (a `directional` emitter) and the environment (a `constant` one).
    pub lights: Lights,
    /// Image size, samples per pixel, seed, `max_depth` and `rr_depth`.
    pub settings: Settings,
    /// The `sigma_t` volume file, as the scene names it (Mitsuba resolves a relative name in
    /// the scene's directory); XML-escaped when written.
    pub sigma_t_file: String,
    /// The `albedo` volume file, named as [`sigma_t_file`](Self::sigma_t_file) is.
    pub albedo_file: String,
    /// Lines written as a comment at the top of the scene.
    pub notes: Vec<String>,
}

impl GridScene {
    /// The scene of `medium`'s box with the default file names.
    #[must_use]
    pub fn new(
        medium: &GridMedium<'_>,
        camera: Camera,
        lights: Lights,
        settings: Settings,
    ) -> Self {
        GridScene {
            bounds: medium.bounds(),
            camera,
            lights,
            settings,
            sigma_t_file: SIGMA_T_FILE.to_string(),
            albedo_file: ALBEDO_FILE.to_string(),
            notes: vec![RENDERER_DIFFERENCE.to_string()],
        }
    }

    /// The scene in Mitsuba 3's XML format (`version="3.0.0"`).
    #[must_use]
    pub fn to_xml(&self) -> String {
        let mut x = String::from("<?xml version=\"1.0\" encoding=\"utf-8\"?>\n");
        x.push_str("<!--\n  Written by nonexp export.");
        for note in &self.notes {
            let _ = write!(x, "\n  {}", note.replace("--", "- -"));
        }
        x.push_str("\n-->\n<scene version=\"3.0.0\">\n");
        self.integrator(&mut x);
        // The medium comes first: the sensor refers to it when the eye is inside the box.
        self.medium(&mut x);
        self.sensor(&mut x);
        self.emitters(&mut x);
        x.push_str("</scene>\n");
        x
    }

    fn integrator(&self, x: &mut String) {
        let s = &self.settings;
        let _ = write!(
            x,
            "  <integrator type=\"volpath\">\n    <integer name=\"max_depth\" value=\"{}\"/>\n    \
             <integer name=\"rr_depth\" value=\"{}\"/>\n  </integrator>\n",
            s.max_depth, s.rr_depth
        );
    }

    fn sensor(&self, x: &mut String) {
        let (c, s) = (&self.camera, &self.settings);
        let (near, far) = self.clip_range();
        let _ = write!(
            x,
            "  <sensor type=\"perspective\">\n    <string name=\"fov_axis\" value=\"y\"/>\n    \
             <float name=\"fov\" value=\"{}\"/>\n    <float name=\"near_clip\" value=\"{near}\"/>\n    \
             <float name=\"far_clip\" value=\"{far}\"/>\n    <transform name=\"to_world\">\n      \
             <lookat origin=\"{}\" target=\"{}\" up=\"{}\"/>\n    </transform>\n",
            c.vfov_degrees,
            triple(c.eye),
            triple(c.target),
            triple(c.up)
        );
        if self.eye_inside() {
            x.push_str("    <ref name=\"medium\" id=\"grid\"/>\n");
        }
        let _ = write!(
            x,
            "    <sampler type=\"independent\">\n      <integer name=\"sample_count\" value=\"{}\"/>\n      \
             <integer name=\"seed\" value=\"{}\"/>\n    </sampler>\n    <film type=\"hdrfilm\">\n      \
             <integer name=\"width\" value=\"{}\"/>\n      <integer name=\"height\" value=\"{}\"/>\n      \
             <string name=\"pixel_format\" value=\"rgb\"/>\n      <rfilter type=\"{}\"/>\n    </film>\n  </sensor>\n",
            s.spp.max(1),
            s.seed,
            s.width,
            s.height,
            match s.filter {
                PixelFilter::Box => "box",
                PixelFilter::Gaussian => "gaussian",
            }
        );
    }

    fn emitters(&self, x: &mut String) {
        if let Some(sun) = self.lights.sun {
            let _ = write!(
                x,
                "  <emitter type=\"directional\">\n    <vector name=\"direction\" value=\"{}\"/>\n    \
                 <rgb name=\"irradiance\" value=\"{}\"/>\n  </emitter>\n",
                triple(sun.direction),
                triple(sun.irradiance)
            );
        }
        let _ = write!(
            x,
            "  <emitter type=\"constant\">\n    <rgb name=\"radiance\" value=\"{}\"/>\n  </emitter>\n",
            triple(self.lights.environment)
        );
    }

    fn medium(&self, x: &mut String) {
        let (lo, hi) = self.bounds;
        let unit_cube = matrix(lo, core::array::from_fn(|a| hi[a] - lo[a]));
        x.push_str("  <medium type=\"heterogeneous\" id=\"grid\">\n");
        for (name, file) in [("sigma_t", &self.sigma_t_file), ("albedo", &self.albedo_file)] {
            let _ = write!(
                x,
                "    <volume type=\"gridvolume\" name=\"{name}\">\n      \
                 <string name=\"filename\" value=\"{}\"/>\n      \
                 <string name=\"filter_type\" value=\"nearest\"/>\n      \
                 <boolean name=\"use_grid_bbox\" value=\"false\"/>\n      \
                 <transform name=\"to_world\">\n        <matrix value=\"{unit_cube}\"/>\n      \
                 </transform>\n    </volume>\n",
                escape(file)
            );
        }
        x.push_str(
            "    <float name=\"scale\" value=\"1\"/>\n    <phase type=\"isotropic\"/>\n  </medium>\n",
        );
        // Mitsuba's cube is [-1, 1]^3.
        let centre = core::array::from_fn(|a| 0.5 * (lo[a] + hi[a]));
        let half = core::array::from_fn(|a| 0.5 * (hi[a] - lo[a]));
        let _ = write!(
            x,
            "  <shape type=\"cube\">\n    <transform name=\"to_world\">\n      <matrix value=\"{}\"/>\n    \
             </transform>\n    <bsdf type=\"null\"/>\n    <ref name=\"interior\" id=\"grid\"/>\n  </shape>\n",
            matrix(centre, half)
        );
    }

    /// Whether the eye is inside the box (then the sensor starts in the medium).
    fn eye_inside(&self) -> bool {
        let (lo, hi) = self.bounds;
        (0..3).all(|a| lo[a] < self.camera.eye[a] && self.camera.eye[a] < hi[a])
    }

    /// Mitsuba's clip planes: rays start `near_clip` from the eye (ours start at the eye) and
    /// end at `far_clip`. Mitsuba's defaults (0.01, 10^4) unless the scene's scale needs more.
    fn clip_range(&self) -> (f64, f64) {
        let (lo, hi) = self.bounds;
        let e = self.camera.eye;
        let span = (0..3).map(|a| (hi[a] - lo[a]).powi(2)).sum::<f64>().sqrt();
        let to_box: f64 =
            (0..3).map(|a| (lo[a] - e[a]).max(e[a] - hi[a]).max(0.0).powi(2)).sum::<f64>().sqrt();
        let far_corner: f64 = (0..3)
            .map(|a| (e[a] - lo[a]).abs().max((e[a] - hi[a]).abs()).powi(2))
            .sum::<f64>()
            .sqrt();
        let near = 0.01f64.min(1e-3 * span).min(if to_box > 0.0 { 0.5 * to_box } else { 1.0 });
        (near, 1e4f64.max(4.0 * far_corner))
    }
}

/// `"x, y, z"`, each in Rust's shortest round-trip form.
fn triple<T: std::fmt::Display>(v: [T; 3]) -> String {
    format!("{}, {}, {}", v[0], v[1], v[2])
}

/// The row-major 4x4 matrix `translate(t) * scale(s)`, as Mitsuba's `<matrix value=...>`.
fn matrix(t: [f64; 3], s: [f64; 3]) -> String {
    format!("{} 0 0 {} 0 {} 0 {} 0 0 {} {} 0 0 0 1", s[0], t[0], s[1], t[1], s[2], t[2])
}

/// Text for an XML attribute value.
fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for ch in text.chars() {
        match ch {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            _ => out.push(ch),
        }
    }
    out
}

/// The grid's `sigma_t` as the scene's one-channel `.vol` (0 in empty voxels).
///
/// # Errors
/// Writing to `w` failed.
pub fn write_sigma_t(grid: &SparseGrid, w: impl Write) -> io::Result<()> {
    vol::write_vol(grid, w)
}

/// The medium's albedo as the scene's three-channel (RGB) `.vol`: the grid's albedo channels
/// where it has them, the medium's constant albedo elsewhere ([`GridMedium::albedo`]).
///
/// # Errors
/// Writing to `w` failed.
pub fn write_albedo(medium: &GridMedium<'_>, w: impl Write) -> io::Result<()> {
    let grid = medium.grid();
    let (o, vs) = (grid.origin().map(f64::from), f64::from(grid.voxel_size()));
    vol::write_vol_channels(grid, w, |i, j, k| {
        let point = core::array::from_fn(|a| o[a] + (f64::from([i, j, k][a]) + 0.5) * vs);
        medium.albedo([i, j, k], point)
    })
}

/// Writes [`FILES`] into the directory `dir` (created if missing), each atomically: the volumes of `medium`
/// and `scene` (whose file names should be the defaults). Returns the paths written.
///
/// # Errors
/// Writing a file failed (the message names it).
pub fn save(dir: &Path, medium: &GridMedium<'_>, scene: &GridScene) -> io::Result<Vec<PathBuf>> {
    let named =
        |path: &Path, e: io::Error| io::Error::new(e.kind(), format!("{}: {e}", path.display()));
    std::fs::create_dir_all(dir)
        .map_err(|e| io::Error::new(e.kind(), format!("creating {}: {e}", dir.display())))?;
    let mut written = Vec::new();
    for name in FILES {
        let path = dir.join(name);
        write_with(&path, |w| write_file(name, medium, scene, w)).map_err(|e| named(&path, e))?;
        written.push(path);
    }
    Ok(written)
}

/// Writes the file of [`FILES`] named `name` into `w`: for callers that put files in place
/// themselves (all of a run's outputs at once, say).
pub fn write_file(
    name: &str,
    medium: &GridMedium<'_>,
    scene: &GridScene,
    w: &mut dyn Write,
) -> io::Result<()> {
    match name {
        SIGMA_T_FILE => write_sigma_t(medium.grid(), w),
        ALBEDO_FILE => write_albedo(medium, w),
        _ => w.write_all(scene.to_xml().as_bytes()),
    }
}

/// What of the grid a Mitsuba scene leaves out, one sentence each (empty if nothing).
#[must_use]
pub fn unsupported(grid: &SparseGrid) -> Vec<String> {
    let mut out = Vec::new();
    let gamma = match grid.gamma() {
        ChannelData::Constant(g) if *g == 1.0 => None,
        ChannelData::Constant(g) => Some(format!("is {g} everywhere")),
        _ => Some("varies per voxel".to_string()),
    };
    if let Some(how) = gamma {
        out.push(format!(
            "gamma {how}: Mitsuba 3 has only Beer-Lambert transmittance, so the scene renders \
             the grid as exponential (gamma = 1), as 'nonexp render --exp' does"
        ));
    }
    if !grid.splits().is_empty() {
        out.push(format!(
            "the {} split voxels are written whole (a dense volume has one value per voxel): \
             sigma_t of their first part, albedo of the part holding the voxel centre",
            grid.splits().len()
        ));
    }
    if SGGX_CHANNELS.iter().any(|&k| grid.channel(k).is_some()) {
        out.push(
            "the SGGX channels (direction-dependent extinction) are dropped: Mitsuba 3's \
             heterogeneous medium has isotropic extinction"
                .to_string(),
        );
    }
    out
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn xml_has_the_conventions() {
        let grid = SparseGrid::from_dense(2, &[1.0; 8], None)
            .unwrap()
            .with_placement([1.0, -2.0, 0.5], 0.25)
            .unwrap();
        let medium = GridMedium::new(&grid);
        let camera = Camera::framing([1.0, -2.0, 0.5], 0.5);
        let mut scene = GridScene::new(&medium, camera, Lights::default(), Settings::default());
        scene.notes.push("a -- note".into());
        let xml = scene.to_xml();
        for needle in [
            "<string name=\"fov_axis\" value=\"y\"/>",
            "<float name=\"fov\" value=\"24\"/>",
            "<rfilter type=\"box\"/>",
            "<integer name=\"max_depth\" value=\"-1\"/>",
            "<integer name=\"rr_depth\" value=\"5\"/>",
            "<vector name=\"direction\" value=\"-0.3, -1, 0.8\"/>",
            "<rgb name=\"irradiance\" value=\"3, 3, 3\"/>",
            "<rgb name=\"radiance\" value=\"0.3, 0.3, 0.3\"/>",
            "<matrix value=\"0.5 0 0 1 0 0.5 0 -2 0 0 0.5 0.5 0 0 0 1\"/>",
            "<matrix value=\"0.25 0 0 1.25 0 0.25 0 -1.75 0 0 0.25 0.75 0 0 0 1\"/>",
            "a - - note",
        ] {
            assert!(xml.contains(needle), "{needle} not in\n{xml}");
        }
        assert!(!xml.contains("name=\"medium\""), "the eye is outside the box");
        assert_eq!(xml.matches("filter_type\" value=\"nearest\"").count(), 2);
    }

    #[test]
    fn unsupported_features_are_named() {
        let exp = SparseGrid::from_dense(2, &[1.0; 8], None).unwrap();
        assert!(unsupported(&exp).is_empty());
        let half = SparseGrid::from_dense(2, &[1.0; 8], Some(&[0.5; 8])).unwrap();
        assert!(unsupported(&half)[0].contains("gamma is 0.5 everywhere"));
    }
}
