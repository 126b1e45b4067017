//! Prefiltered grids as images: how far a grid's rendering is from the triangle mesh it was
//! prefiltered from (the thesis's Fig. 7.12), what rendering it costs, and how much voxel data
//! a path sample reads (the paper's Table 1).
//!
//! Each scene is generated, voxelized and fitted in memory by the same library calls as
//! `nonexp scene`, `voxelize` and `fit` (so with their defaults the grids are the files those
//! commands write). The mesh and every grid are rendered by one path tracer with one camera,
//! framing the mesh's bounding box, and one set of lights, so two images differ only by what
//! the grid gets wrong, plus Monte Carlo noise. The noise is measured too: the mesh rendered a
//! second time with a seed far from the first ([`Method::MeshReseeded`]).
//!
//! The grids compared:
//! - [`Method::Naive`]: the surface voxelization itself (initial `sigma_t`, `gamma = 1`),
//!   rendered with Beer-Lambert;
//! - [`Method::Exp`]: the exponential fit, rendered with Beer-Lambert;
//! - [`Method::Nonexp`]: the non-exponential fit, rendered with the model;
//! - [`Method::NonexpSplit`]: the non-exponential fit of the split voxelization (its
//!   mixed-normal voxels cut in two parts), rendered with the model.
//!
//! Render cost is timed on the two fitted grids, at the same image size, samples and threads,
//! their renders alternating (exp, nonexp, then nonexp, exp, ...) so that the machine's drifts
//! hit both alike; the ratio is taken per pass and its median reported.

use std::time::Instant;

use nonexp_grid::SparseGrid;
use nonexp_prefilter::appearance;
use nonexp_prefilter::fit::{FitOptions, FitReport, Problem};
use nonexp_prefilter::mesh::{Mesh, RayCaster};
use nonexp_prefilter::voxelize::{self, VoxelizeOptions};
use nonexp_prefilter::{pipeline, scene, Result};
use nonexp_render::face_class::{classify, FaceClass};
use nonexp_render::image::{Difference, Image};
use nonexp_render::lights::Lights;
use nonexp_render::medium::GridMedium;
use nonexp_render::mesh::MeshScene;
use nonexp_render::path::{render, Settings};
use nonexp_render::scene::Scene;
use nonexp_simd::camera::Camera;
use nonexp_simd::march::MarchOptions;

use crate::timing::{median_of, min_of};

/// Added to the seed for the second rendering of the mesh: far from the first, because renders
/// with nearby seeds (1 and 2) had correlated block means and understated the noise.
pub const RESEED: u64 = 0x9E37_79B9_7F4A_7C15;

/// What an image shows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Method {
    /// The triangle mesh: the reference.
    Mesh,
    /// The mesh again with another seed: the noise floor of the comparison.
    MeshReseeded,
    /// The surface voxelization (initial `sigma_t`, `gamma = 1`), Beer-Lambert.
    Naive,
    /// The exponential fit, Beer-Lambert.
    Exp,
    /// The non-exponential fit, the model's transmittance.
    Nonexp,
    /// The non-exponential fit of the split voxelization (mixed-normal voxels cut in two).
    NonexpSplit,
}

impl Method {
    /// Every image of a case, in the order it renders and lists them
    /// ([`CaseResult::methods`]).
    pub const ALL: [Method; 6] = [
        Method::Mesh,
        Method::MeshReseeded,
        Method::Naive,
        Method::Exp,
        Method::Nonexp,
        Method::NonexpSplit,
    ];

    /// The name in tables and files.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Method::Mesh => "mesh",
            Method::MeshReseeded => "mesh-reseeded",
            Method::Naive => "naive",
            Method::Exp => "exp",
            Method::Nonexp => "nonexp",
            Method::NonexpSplit => "nonexp-split",
        }
    }

    /// The transmittance a grid is rendered with: `Some(true)` Beer-Lambert, `Some(false)` the
    /// non-exponential model, `None` for the mesh.
    #[must_use]
    pub fn exponential(self) -> Option<bool> {
        match self {
            Method::Mesh | Method::MeshReseeded => None,
            Method::Naive | Method::Exp => Some(true),
            Method::Nonexp | Method::NonexpSplit => Some(false),
        }
    }
}

/// What a render read and cost.
#[derive(Clone, Debug, PartialEq)]
pub struct Figures {
    /// Path samples per render: width x height x samples per pixel.
    pub samples: u64,
    /// Wall seconds of each timed render of this image (all alike but for the time).
    pub wall_s: Vec<f64>,
    /// Bytes of non-empty voxel data read per path sample (`Rendered::bytes_per_sample`).
    pub bytes_per_sample: f64,
    /// Occupied voxels whose payload was read, per path sample.
    pub voxels_per_sample: f64,
    /// Voxel-level DDA steps per path sample.
    pub voxel_steps_per_sample: f64,
}

impl Figures {
    /// Path samples per second, from the median wall time.
    #[must_use]
    pub fn samples_per_s(&self) -> f64 {
        self.samples as f64 / median_of(&mut self.wall_s.clone()).max(1e-9)
    }
}

/// One render: its image and figures.
#[derive(Clone, Debug)]
pub struct Shot {
    /// The rendered image (linear RGB); every timed render of it gives the same image,
    /// the seed being the same.
    pub image: Image,
    /// What the render read and cost.
    pub figures: Figures,
}

/// Renders `scene` once, timed.
#[must_use]
pub fn shoot<S: Scene + ?Sized>(
    scene: &S,
    lights: &Lights,
    camera: &Camera,
    settings: &Settings,
) -> Shot {
    let start = Instant::now();
    let r = render(scene, lights, camera, settings);
    let wall = start.elapsed().as_secs_f64();
    let per = |v: u64| v as f64 / r.samples.max(1) as f64;
    let figures = Figures {
        samples: r.samples,
        wall_s: vec![wall],
        bytes_per_sample: r.bytes_per_sample(),
        voxels_per_sample: per(r.counts.occupied_voxels),
        voxel_steps_per_sample: per(r.counts.voxel_steps),
    };
    Shot { image: r.image, figures }
}

/// The marcher options a grid is rendered with: the exact DDA, Beer-Lambert or the model.
#[must_use]
pub fn march_options(exponential: bool) -> MarchOptions {
    if exponential {
        MarchOptions::exact().exponential()
    } else {
        MarchOptions::exact()
    }
}

/// The camera of every image of a mesh: [`Camera::showing`] its bounding box.
#[must_use]
pub fn camera_for(mesh: &Mesh, settings: &Settings) -> Camera {
    let (lo, hi) = mesh.bounds();
    Camera::showing(lo.map(f64::from), hi.map(f64::from), settings.width, settings.height)
}

/// How to prefilter and render.
#[derive(Clone, Debug)]
pub struct EvalOptions {
    /// Samples per pixel, seed, path length and pixel filter of every grid image; its image
    /// size too, unless [`image_per_resolution`](Self::image_per_resolution).
    pub settings: Settings,
    /// Render each resolution's images at `n x n` pixels (the thesis's protocol: image
    /// resolution equal to grid resolution).
    pub image_per_resolution: bool,
    /// The mesh reference's samples per pixel, in multiples of the grids'.
    pub mesh_spp_factor: u32,
    /// Settings of the pictures in the montages, rendered once more per image (`None`: the
    /// measured images themselves).
    pub display: Option<Settings>,
    /// The lights of every image, the mesh's and the grids' alike.
    pub lights: Lights,
    /// `nonexp voxelize`'s options (its defaults: SGGX matrices, 64 chords per voxel).
    pub voxelize: VoxelizeOptions,
    /// `nonexp fit`'s options; `exponential` is set per fit.
    pub fit: FitOptions,
    /// Refit each fitted grid's albedo to the mesh's colour along exterior rays, as `nonexp
    /// fit` does by default ([`appearance::fit_albedo`]).
    pub appearance: bool,
    /// Timed renders of each fitted grid (at least one: the one whose image is kept).
    pub timing_passes: u32,
    /// Scene seed (`city` and `trees` use it).
    pub scene_seed: u64,
}

impl Default for EvalOptions {
    fn default() -> Self {
        EvalOptions {
            settings: Settings::default(),
            image_per_resolution: false,
            mesh_spp_factor: 1,
            display: None,
            lights: Lights::default(),
            voxelize: VoxelizeOptions::default(),
            fit: FitOptions::default(),
            appearance: true,
            timing_passes: 3,
            scene_seed: 1,
        }
    }
}

impl EvalOptions {
    /// Progress steps of one scene at `resolutions` (see [`evaluate_scene`]).
    #[must_use]
    pub fn steps(&self, resolutions: usize) -> u64 {
        let per_case = 7 + 3 * u64::from(self.fit.epochs) + 2 * u64::from(self.passes());
        resolutions as u64 * per_case
    }

    fn passes(&self) -> u32 {
        self.timing_passes.max(1)
    }

    /// The grids' settings at resolution `n`.
    #[must_use]
    pub fn settings_at(&self, n: u32) -> Settings {
        match self.image_per_resolution {
            true => Settings { width: n, height: n, ..self.settings },
            false => self.settings,
        }
    }
}

/// An image's brightness against the mesh's: the ratio of its sum over the pixels that show
/// the mesh to the mesh's sum there, per channel, and (channels averaged) per face class.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Brightness {
    /// Red, green and blue: 1 is as bright as the mesh, below 1 darker; NaN where the mesh
    /// sums to 0.
    pub channels: [f64; 3],
    /// In the order of [`FaceClass::ALL`]; NaN for a class no pixel shows.
    pub classes: [f64; 4],
}

impl Brightness {
    /// `image` against `mesh` over the pixels `classes` gives a class.
    #[must_use]
    pub fn of(image: &Image, mesh: &Image, classes: &[Option<FaceClass>]) -> Brightness {
        let (mut num, mut den) = ([0.0f64; 3], [0.0f64; 3]);
        let (mut cnum, mut cden) = ([0.0f64; 4], [0.0f64; 4]);
        for ((a, m), class) in image.pixels.iter().zip(&mesh.pixels).zip(classes) {
            let Some(class) = class else { continue };
            for c in 0..3 {
                num[c] += f64::from(a[c]);
                den[c] += f64::from(m[c]);
                cnum[class.index()] += f64::from(a[c]);
                cden[class.index()] += f64::from(m[c]);
            }
        }
        let ratio = |n: f64, d: f64| if d > 0.0 { n / d } else { f64::NAN };
        Brightness {
            channels: core::array::from_fn(|c| ratio(num[c], den[c])),
            classes: core::array::from_fn(|k| ratio(cnum[k], cden[k])),
        }
    }
}

/// What a fit did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FitSummary {
    /// Epochs the fit ran ([`FitOptions::epochs`]).
    pub epochs: u32,
    /// Wall seconds of the fit, its held-out evaluations included and the appearance step not
    /// ([`FitReport::wall_s`]).
    pub wall_s: f64,
    /// Mean `|T - T_ref|` per training segment over the last epoch ([`FitReport::train_l1`]).
    pub train_l1: f64,
    /// Mean `|T - T_ref|` per held-out segment with the voxelization's starting parameters,
    /// before the first step.
    pub initial_heldout_l1: f64,
    /// Mean `|T - T_ref|` per held-out segment with the fitted parameters (after any snapping
    /// of modes): the fit's result.
    pub heldout_l1: f64,
    /// Seconds of the appearance step after the fit, if there was one.
    pub appearance_s: Option<f64>,
}

impl FitSummary {
    fn of(report: &FitReport, epochs: u32) -> FitSummary {
        FitSummary {
            epochs,
            wall_s: report.wall_s,
            train_l1: report.train_l1,
            initial_heldout_l1: report.initial_heldout_l1,
            heldout_l1: report.heldout_l1,
            appearance_s: None,
        }
    }
}

/// One image of a case and its difference to the mesh's.
#[derive(Clone, Debug)]
pub struct MethodResult {
    /// Which image this is.
    pub method: Method,
    /// The image and its figures; for the exp and nonexp fits, the wall time of every timing
    /// pass.
    pub shot: Shot,
    /// `shot` against the mesh's first image.
    pub difference: Difference,
    /// The fit that made the grid; `None` for the mesh's images and the naive voxelization.
    pub fit: Option<FitSummary>,
    /// The image's Monte Carlo variance per pixel and channel: half the MSE between its
    /// renders with two distant seeds.
    pub noise_var: f64,
    /// The squared error with the noise of both images taken out: `MSE(A, M) - var(A) -
    /// var(M)` (for the mesh rows, `var(M)` and 0).
    pub bias2: f64,
    /// The image's brightness against the mesh's first image, over the pixels that show the
    /// mesh.
    pub brightness: Brightness,
    /// The montage's picture of it (`EvalOptions::display`), or `None` to show `shot`'s image.
    pub display: Option<Image>,
}

impl MethodResult {
    /// The picture to show.
    #[must_use]
    pub fn picture(&self) -> &Image {
        self.display.as_ref().unwrap_or(&self.shot.image)
    }
}

/// One scene at one resolution.
#[derive(Clone, Debug)]
pub struct CaseResult {
    /// Voxels along each edge of the grids' cube.
    pub resolution: u32,
    /// Occupied voxels of the surface voxelization; the exp and nonexp fits keep the same
    /// voxels.
    pub occupied_voxels: u32,
    /// Wall seconds of the (unsplit) surface voxelization.
    pub voxelize_s: f64,
    /// In the order of [`Method::ALL`].
    pub methods: Vec<MethodResult>,
    /// Per timing pass, the nonexp render's wall time over the exp render's.
    pub time_ratios: Vec<f64>,
}

impl CaseResult {
    /// The result of `method`'s image; every case has one of each of [`Method::ALL`].
    #[must_use]
    pub fn method(&self, method: Method) -> Option<&MethodResult> {
        self.methods.iter().find(|m| m.method == method)
    }

    /// The difference of `method`'s image to the mesh's.
    #[must_use]
    pub fn mse(&self, method: Method) -> Option<f64> {
        self.method(method).map(|m| m.difference.mse)
    }

    /// `method`'s squared error with the noise taken out ([`MethodResult::bias2`]).
    #[must_use]
    pub fn bias2(&self, method: Method) -> Option<f64> {
        self.method(method).map(|m| m.bias2)
    }

    /// The mesh image's own noise variance.
    #[must_use]
    pub fn noise_var(&self) -> Option<f64> {
        self.method(Method::Mesh).map(|m| m.noise_var)
    }

    /// Median over the timing passes of nonexp render time / exp render time.
    #[must_use]
    pub fn time_ratio(&self) -> f64 {
        median_of(&mut self.time_ratios.clone())
    }

    /// The nonexp render's best time over the exp render's best time: the least disturbed
    /// pass of each, on a machine shared with other work.
    #[must_use]
    pub fn best_time_ratio(&self) -> f64 {
        let best = |m| self.method(m).map_or(f64::NAN, |x| min_of(&x.shot.figures.wall_s));
        best(Method::Nonexp) / best(Method::Exp)
    }
}

/// One scene at every resolution.
#[derive(Clone, Debug)]
pub struct SceneResult {
    /// The scene's name, as `nonexp scene` takes it.
    pub name: String,
    /// Triangles of the scene's mesh (the reference every grid is compared with).
    pub triangles: usize,
    /// The camera of the last resolution (all frame the mesh's box alike).
    pub camera: Camera,
    /// One per resolution, in the order asked.
    pub cases: Vec<CaseResult>,
}

/// Generates, voxelizes, fits and renders scene `name` at each of `resolutions`.
/// `progress(steps, what)` reports [`EvalOptions::steps`] in all.
///
/// # Errors
/// An unknown scene name ([`nonexp_prefilter::Error::Input`]), a resolution the voxelizer
/// refuses, or a grid that cannot be built.
pub fn evaluate_scene(
    name: &str,
    resolutions: &[u32],
    options: &EvalOptions,
    progress: &mut dyn FnMut(u64, &str),
) -> Result<SceneResult> {
    let mesh = pipeline::mesh_of(&scene::generate(name, options.scene_seed)?);
    let caster = RayCaster::new(&mesh)?;
    let triangles = mesh.triangles.len();
    let mut camera = camera_for(&mesh, &options.settings);
    let mut cases = Vec::with_capacity(resolutions.len());
    for &n in resolutions {
        camera = camera_for(&mesh, &options.settings_at(n));
        let case = evaluate_case(&mesh, &caster, n, &camera, options, &mut |k, w| {
            progress(k, &format!("{name} {n}^3 {w}"));
        })?;
        cases.push(case);
    }
    Ok(SceneResult { name: name.to_string(), triangles, camera, cases })
}

/// The mesh's two images, its face classes and its display picture at one image size.
struct Reference {
    first: Image,
    second: Image,
    classes: Vec<Option<FaceClass>>,
    noise_var: f64,
}

/// Two renders of `scene` with distant seeds, the first timed.
fn two_seeds<S: Scene + ?Sized>(
    scene: &S,
    lights: &Lights,
    camera: &Camera,
    settings: &Settings,
) -> (Shot, Image) {
    let first = shoot(scene, lights, camera, settings);
    let second = render(scene, lights, camera, &reseeded(settings)).image;
    (first, second)
}

/// `settings` with the seed moved by [`RESEED`]: the second image of every pair.
fn reseeded(settings: &Settings) -> Settings {
    Settings { seed: settings.seed.wrapping_add(RESEED), ..*settings }
}

fn mse(a: &Image, b: &Image) -> f64 {
    a.difference(b).map_or(f64::NAN, |d| d.mse)
}

/// `shot` (with its reseeded `second` image) against the mesh.
fn judge(
    method: Method,
    shot: Shot,
    second: &Image,
    reference: &Reference,
    fit: Option<FitSummary>,
    display: Option<Image>,
) -> MethodResult {
    let difference = shot.image.difference(&reference.first).unwrap_or(Difference {
        mse: f64::NAN,
        rmse: f64::NAN,
        max_abs: f64::NAN,
        non_finite: 0,
    });
    let noise_var = 0.5 * mse(&shot.image, second);
    let bias2 = match method {
        Method::Mesh | Method::MeshReseeded => reference.noise_var,
        _ => difference.mse - noise_var - reference.noise_var,
    };
    let brightness = Brightness::of(&shot.image, &reference.first, &reference.classes);
    MethodResult { method, shot, difference, fit, noise_var, bias2, brightness, display }
}

/// The mesh and every grid of one resolution, each rendered with two seeds and compared with
/// the mesh's first image.
fn evaluate_case(
    mesh: &Mesh,
    caster: &RayCaster,
    n: u32,
    camera: &Camera,
    options: &EvalOptions,
    progress: &mut dyn FnMut(u64, &str),
) -> Result<CaseResult> {
    let lights = &options.lights;
    let settings = options.settings_at(n);
    let mesh_settings =
        Settings { spp: settings.spp.saturating_mul(options.mesh_spp_factor.max(1)), ..settings };
    let display_camera = options.display.map(|d| (camera_for(mesh, &d), d));
    let picture =
        |scene: &dyn Scene| display_camera.as_ref().map(|(c, d)| render(scene, lights, c, d).image);
    progress(0, "mesh");
    let mesh_scene = MeshScene::new(mesh.clone())?;
    let (mesh_shot, mesh_second) = two_seeds(&mesh_scene, lights, camera, &mesh_settings);
    let classes = classify(&mesh_scene, lights, camera, settings.width, settings.height);
    let reference = Reference {
        noise_var: 0.5 * mse(&mesh_shot.image, &mesh_second),
        first: mesh_shot.image.clone(),
        second: mesh_second,
        classes,
    };
    let mut methods = vec![judge(
        Method::Mesh,
        mesh_shot.clone(),
        &reference.second,
        &reference,
        None,
        picture(&mesh_scene),
    )];
    let mesh_again = Shot { image: reference.second.clone(), figures: mesh_shot.figures.clone() };
    methods.push(judge(Method::MeshReseeded, mesh_again, &reference.first, &reference, None, None));
    progress(2, "voxelize");
    let start = Instant::now();
    let placement = voxelize::placement(mesh.bounds(), n);
    let grid = voxelize::voxelize(mesh, caster, &placement, &options.voxelize, |_| {})?;
    let voxelize_s = start.elapsed().as_secs_f64();
    progress(1, "naive render");
    let naive = GridMedium::new(&grid).with_options(march_options(true));
    let (naive_shot, naive_second) = two_seeds(&naive, lights, camera, &settings);
    methods.push(judge(
        Method::Naive,
        naive_shot,
        &naive_second,
        &reference,
        None,
        picture(&naive),
    ));
    progress(1, "fit");
    let problem = Problem::new(&grid, caster);
    let (exp_grid, exp_fit) = fit(&problem, mesh, caster, true, options, progress)?;
    let (nonexp_grid, nonexp_fit) = fit(&problem, mesh, caster, false, options, progress)?;
    let (exp_shot, nonexp_shot, time_ratios) =
        timed_pair(&exp_grid, &nonexp_grid, camera, &settings, options, progress);
    for (method, grid, shot, summary) in [
        (Method::Exp, &exp_grid, exp_shot, exp_fit),
        (Method::Nonexp, &nonexp_grid, nonexp_shot, nonexp_fit),
    ] {
        let exponential = method == Method::Exp;
        let medium = GridMedium::new(grid).with_options(march_options(exponential));
        let second = render(&medium, lights, camera, &reseeded(&settings)).image;
        methods.push(judge(method, shot, &second, &reference, Some(summary), picture(&medium)));
    }
    progress(1, "split voxelize");
    let split_options = VoxelizeOptions { split: true, ..options.voxelize };
    let split = voxelize::voxelize(mesh, caster, &placement, &split_options, |_| {})?;
    let split_problem = Problem::new(&split, caster);
    let (split_grid, split_fit) = fit(&split_problem, mesh, caster, false, options, progress)?;
    let split_medium = GridMedium::new(&split_grid).with_options(march_options(false));
    let (split_shot, split_second) = two_seeds(&split_medium, lights, camera, &settings);
    progress(1, "split render");
    let split_picture = picture(&split_medium);
    methods.push(judge(
        Method::NonexpSplit,
        split_shot,
        &split_second,
        &reference,
        Some(split_fit),
        split_picture,
    ));
    progress(1, "done");
    Ok(CaseResult {
        resolution: n,
        occupied_voxels: grid.occupied_voxels(),
        voxelize_s,
        methods,
        time_ratios,
    })
}

/// Fits one model from the voxelization, then its albedo if the options say so; one progress
/// step per epoch.
fn fit(
    problem: &Problem<'_>,
    mesh: &Mesh,
    caster: &RayCaster,
    exponential: bool,
    options: &EvalOptions,
    progress: &mut dyn FnMut(u64, &str),
) -> Result<(SparseGrid, FitSummary)> {
    let fit_options = FitOptions { exponential, ..options.fit.clone() };
    let model = if exponential { "exp" } else { "nonexp" };
    let mut done = 0u32;
    let report = problem.fit(&fit_options, |epoch, loss| {
        if epoch + 1 > done {
            progress(u64::from(epoch + 1 - done), &format!("{model} fit, L1 {loss:.4}"));
            done = epoch + 1;
        }
    });
    progress(u64::from(fit_options.epochs.saturating_sub(done)), model);
    let mut grid = problem.fitted_grid(&report.params)?;
    let mut summary = FitSummary::of(&report, fit_options.epochs);
    if options.appearance {
        let (_, seconds) =
            appearance::refit(&mut grid, mesh, caster, fit_options.seed, exponential)?;
        summary.appearance_s = Some(seconds);
    }
    Ok((grid, summary))
}

/// Renders the exp fit (Beer-Lambert) and the nonexp fit (the model) `passes` times each,
/// alternating which goes first; returns both shots (every wall time recorded) and the
/// per-pass ratios nonexp / exp.
fn timed_pair(
    exp_grid: &SparseGrid,
    nonexp_grid: &SparseGrid,
    camera: &Camera,
    settings: &Settings,
    options: &EvalOptions,
    progress: &mut dyn FnMut(u64, &str),
) -> (Shot, Shot, Vec<f64>) {
    let exp = GridMedium::new(exp_grid).with_options(march_options(true));
    let nonexp = GridMedium::new(nonexp_grid).with_options(march_options(false));
    let go = |medium: &GridMedium<'_>| shoot(medium, &options.lights, camera, settings);
    let (mut e, mut x): (Option<Shot>, Option<Shot>) = (None, None);
    let mut ratios = Vec::new();
    for pass in 0..options.passes() {
        let (a, b) = if pass % 2 == 0 {
            let a = go(&exp);
            progress(1, "exp render");
            (a, go(&nonexp))
        } else {
            let b = go(&nonexp);
            progress(1, "nonexp render");
            (go(&exp), b)
        };
        progress(1, "renders");
        ratios.push(wall(&b) / wall(&a).max(1e-12));
        e = Some(keep(e, a));
        x = Some(keep(x, b));
    }
    let none = || Shot { image: empty_image(), figures: empty_figures() };
    (e.unwrap_or_else(none), x.unwrap_or_else(none), ratios)
}

fn empty_image() -> Image {
    Image::filled(0, 0, [0.0; 3])
}

fn empty_figures() -> Figures {
    Figures {
        samples: 0,
        wall_s: Vec::new(),
        bytes_per_sample: 0.0,
        voxels_per_sample: 0.0,
        voxel_steps_per_sample: 0.0,
    }
}

fn wall(shot: &Shot) -> f64 {
    shot.figures.wall_s.first().copied().unwrap_or(f64::NAN)
}

/// The first shot, with the wall time of `next` appended (the images are the same: the seed is).
fn keep(first: Option<Shot>, next: Shot) -> Shot {
    match first {
        None => next,
        Some(mut s) => {
            s.figures.wall_s.extend(next.figures.wall_s);
            s
        }
    }
}
