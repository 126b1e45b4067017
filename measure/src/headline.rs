//! The headline speed ratios, each measured side by side in one run: packets against the scalar
//! marcher (coherent and incoherent rays), non-exponential against exponential marching, two
//! threads against one, the same on a fitted scene ([`crate::fitted`]), and the f32 inverse
//! against the published Newton-5.

use std::hint::black_box;

use nonexp_grid::procedural::{random_grid, shell};
use nonexp_grid::SparseGrid;
use nonexp_simd::camera::Camera;
use nonexp_simd::counters::Counts;
use nonexp_simd::march::{count_many, transmittance_many, MarchOptions};
use nonexp_simd::segment::random_segments;
use nonexp_simd::Segment;

use crate::fitted::{camera_segments, sphere_segments, Fitted};
use crate::inverse::Method;
use crate::sweep::Rng;
use crate::timing::{alternate, checksum, Variant};

/// How much to measure.
#[derive(Clone, Copy, Debug)]
pub struct Settings {
    /// Tiny workloads, for tests: the numbers are not meaningful.
    pub quick: bool,
    /// Timed passes per variant.
    pub passes: u32,
}

/// One variant's timings.
#[derive(Clone, Debug)]
pub struct Timed {
    /// The variant's key ([`Variant::name`]).
    pub name: &'static str,
    /// Seconds of each timed pass, in the order they ran.
    pub times: Vec<f64>,
    /// Median of `times`, seconds per pass: what rates and [`Comparison::ratio`] use.
    pub median: f64,
    /// The fastest of `times`, seconds per pass: the least disturbed by other load.
    pub best: f64,
}

impl From<&Variant<'_>> for Timed {
    fn from(v: &Variant<'_>) -> Self {
        Timed { name: v.name, times: v.times.clone(), median: v.median(), best: v.best() }
    }
}

/// One comparison: two variants over the same work, and the ratio of the second's median
/// pass time to the first's.
#[derive(Clone, Debug)]
pub struct Comparison {
    /// The comparison's name in reports (`packet_vs_scalar_coherent`, `inverse_vs_newton5`,
    /// ...): the key of its ratio in `nonexp bench --json`.
    pub key: &'static str,
    /// The workload in words: grid, rays, transmittance model, threads.
    pub description: String,
    /// Items per pass (segments, or inverse evaluations).
    pub items: usize,
    /// Counts of one pass of the scalar traversal (none for the inverse).
    pub counts: Option<Counts>,
    /// The two variants, the one [`ratio`](Self::ratio) divides by first: a ratio above 1
    /// means the first variant is the faster.
    pub variants: [Timed; 2],
}

impl Comparison {
    /// Median time of the second variant over the first's.
    #[must_use]
    pub fn ratio(&self) -> f64 {
        self.variants[1].median / self.variants[0].median
    }

    /// The same from the best pass of each: less sensitive to other load.
    #[must_use]
    pub fn ratio_best(&self) -> f64 {
        self.variants[1].best / self.variants[0].best
    }
}

/// Everything `nonexp bench` reports.
#[derive(Clone, Debug)]
pub struct Headline {
    /// The marching comparisons, then `inverse_vs_newton5` last.
    pub comparisons: Vec<Comparison>,
    /// Timed passes per variant of each marching comparison ([`Settings::passes`]).
    pub passes: u32,
    /// Timed passes per variant of `inverse_vs_newton5`: twice `passes`, at least 10, as its
    /// passes are short.
    pub inverse_passes: u32,
}

/// Inputs of the inverse comparison: `y` half log-uniform in [1e-6, 1], half uniform in (0, 1];
/// `gamma` uniform in [0, 1].
fn inverse_inputs(n: usize) -> (Vec<f32>, Vec<f32>) {
    let mut rng = Rng::new(11);
    let mut y = Vec::with_capacity(n);
    let mut g = Vec::with_capacity(n);
    for i in 0..n {
        let yi = if i % 2 == 0 { 10f64.powf(-6.0 * rng.uniform()) } else { 1.0 - rng.uniform() };
        y.push((yi as f32).clamp(f32::MIN_POSITIVE, 1.0));
        g.push(rng.uniform() as f32);
    }
    (y, g)
}

fn compare(
    key: &'static str,
    description: String,
    grid: &SparseGrid,
    segs: &[Segment],
    options: &MarchOptions,
    mut variants: [Variant<'_>; 2],
    passes: u32,
) -> Comparison {
    let counts = count_many(grid, segs, options);
    alternate(&mut variants, passes);
    Comparison {
        key,
        description,
        items: segs.len(),
        counts: Some(counts),
        variants: [(&variants[0]).into(), (&variants[1]).into()],
    }
}

/// A pool of exactly `threads` workers.
///
/// # Errors
/// The message of the thread pool that could not start.
pub fn pool(threads: usize) -> Result<rayon::ThreadPool, String> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| format!("cannot start a pool of {threads} threads: {e}"))
}

/// The comparisons [`measure`] makes.
pub const TOTAL: usize = 11;

/// Measures every comparison, the `_fitted` and `sggx_` ones on `fitted` (built by
/// [`crate::fitted::build`] with the same `quick`, outside any timing); `progress(done, total)`
/// after each.
///
/// # Errors
/// When a thread pool cannot start.
pub fn measure(
    settings: Settings,
    fitted: &Fitted,
    mut progress: impl FnMut(usize, usize),
) -> Result<Headline, String> {
    let passes = settings.passes;
    let (n_shell, (cw, ch), n_random, n_inverse) = if settings.quick {
        (32, (40, 25), 2000, 4096)
    } else {
        (128, (400, 250), 100_000, 65_536)
    };
    let shell_grid = shell(n_shell);
    let grid24 = random_grid(24, 0.4, 7);
    let cam = Camera::default().segments(cw, ch);
    let rand_shell = random_segments(n_random, 1);
    let rand24 = random_segments(n_random, 2);
    let exact = MarchOptions::exact();
    let exp = MarchOptions::exact().exponential();
    let pool1 = pool(1)?;
    let pool2 = pool(2)?;
    let mut comparisons = Vec::with_capacity(TOTAL);

    let packet_scalar = |key, description: String, grid: &SparseGrid, segs: &[Segment]| {
        let variants = [
            Variant::new("packet", || {
                checksum(&transmittance_many(grid, segs, &exact.one_thread()))
            }),
            Variant::new("scalar", || {
                checksum(&transmittance_many(grid, segs, &exact.scalar().one_thread()))
            }),
        ];
        compare(key, description, grid, segs, &exact, variants, passes)
    };
    let shell_name = format!("shell({n_shell})");
    comparisons.push(packet_scalar(
        "packet_vs_scalar_coherent",
        format!("{shell_name}, camera {cw}x{ch}, exact non-exp, 1 thread"),
        &shell_grid,
        &cam,
    ));
    progress(comparisons.len(), TOTAL);
    comparisons.push(packet_scalar(
        "packet_vs_scalar_incoherent",
        format!("{shell_name}, {n_random} random segments, exact non-exp, 1 thread"),
        &shell_grid,
        &rand_shell,
    ));
    progress(comparisons.len(), TOTAL);
    comparisons.push(packet_scalar(
        "packet_vs_scalar_incoherent_random24",
        format!("random_grid(24), {n_random} random segments, exact non-exp, 1 thread"),
        &grid24,
        &rand24,
    ));
    progress(comparisons.len(), TOTAL);
    let nonexp_exp = |key, description: String, grid: &SparseGrid, segs: &[Segment]| {
        let variants = [
            Variant::new("exp", || checksum(&transmittance_many(grid, segs, &exp.one_thread()))),
            Variant::new("nonexp", || {
                checksum(&transmittance_many(grid, segs, &exact.one_thread()))
            }),
        ];
        compare(key, description, grid, segs, &exact, variants, passes)
    };
    comparisons.push(nonexp_exp(
        "nonexp_vs_exp",
        format!("{shell_name}, camera {cw}x{ch}, packet marcher, 1 thread"),
        &shell_grid,
        &cam,
    ));
    progress(comparisons.len(), TOTAL);
    comparisons.push(nonexp_exp(
        "nonexp_vs_exp_random24",
        format!("random_grid(24), {n_random} random segments, packet marcher, 1 thread"),
        &grid24,
        &rand24,
    ));
    progress(comparisons.len(), TOTAL);
    let (g, s) = (&shell_grid, &cam);
    let variants = [
        Variant::new("2_threads", || checksum(&pool2.install(|| transmittance_many(g, s, &exact)))),
        Variant::new("1_thread", || checksum(&pool1.install(|| transmittance_many(g, s, &exact)))),
    ];
    comparisons.push(compare(
        "cores_scaling",
        format!("{shell_name}, camera {cw}x{ch}, transmittance_many, pools of 2 and 1 threads"),
        g,
        s,
        &exact,
        variants,
        passes,
    ));
    progress(comparisons.len(), TOTAL);
    let fitted_name =
        format!("fitted city-building {}^3 ({} epochs)", fitted.resolution, fitted.epochs);
    let sphere = sphere_segments(n_random, 3);
    comparisons.push(nonexp_exp(
        "nonexp_vs_exp_fitted",
        format!("{fitted_name}, {n_random} segments from radius 4 into [-1,1]^3, transmittance_many, 1 thread"),
        &fitted.grid,
        &sphere,
    ));
    progress(comparisons.len(), TOTAL);
    let fitted_cam = camera_segments(&fitted.grid, cw, ch);
    comparisons.push(packet_scalar(
        "sggx_packet_vs_scalar",
        format!("{fitted_name}, SGGX, camera {cw}x{ch} framing the grid, exact non-exp, 1 thread"),
        &fitted.grid,
        &fitted_cam,
    ));
    progress(comparisons.len(), TOTAL);
    for (key, lanes, options) in [
        ("split_vs_nonexp_fitted", "transmittance_many", exact.one_thread()),
        ("split_vs_nonexp_fitted_scalar", "scalar marcher", exact.scalar().one_thread()),
    ] {
        let (whole, split) = (&fitted.grid, &fitted.split_grid);
        let variants = [
            Variant::new("nonexp", || checksum(&transmittance_many(whole, &sphere, &options))),
            Variant::new("split", || checksum(&transmittance_many(split, &sphere, &options))),
        ];
        comparisons.push(compare(
            key,
            format!("{fitted_name}, whole and split ({} voxels), {n_random} segments from radius 4 into [-1,1]^3, {lanes}, 1 thread", split.splits().len()),
            split,
            &sphere,
            &exact,
            variants,
            passes,
        ));
        progress(comparisons.len(), TOTAL);
    }

    // The inverse: ours against Newton-5 over the same arrays; each pass is short, so more.
    let (y, gamma) = inverse_inputs(n_inverse);
    let mut out_a = vec![0.0f32; n_inverse];
    let mut out_b = vec![0.0f32; n_inverse];
    let inverse_passes = passes.max(5) * 2;
    let mut inv = [
        Variant::new("ours", || {
            Method::Ours.eval_into(black_box(&y), black_box(&gamma), &mut out_a);
            checksum(&out_a)
        }),
        Variant::new("newton5", || {
            Method::Newton(5).eval_into(black_box(&y), black_box(&gamma), &mut out_b);
            checksum(&out_b)
        }),
    ];
    alternate(&mut inv, inverse_passes);
    comparisons.push(Comparison {
        key: "inverse_vs_newton5",
        description: "scalar f32 inverse, ours vs Newton-5, y half log-uniform [1e-6,1] half uniform, gamma uniform, 1 thread"
            .to_string(),
        items: n_inverse,
        counts: None,
        variants: [(&inv[0]).into(), (&inv[1]).into()],
    });
    progress(comparisons.len(), TOTAL);
    Ok(Headline { comparisons, passes, inverse_passes })
}
