//! `nonexp bench [--json]`: the headline speed ratios, measured side by side in one run; and
//! `nonexp bench --grid G --segments S.csv`: throughput of our exact transmittance on given
//! files (to put next to the OpenVDB peer's numbers on the same data).

use std::fs::File;
use std::hint::black_box;
use std::io::BufReader;
use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result};
use clap::Args;
use nonexp_simd::counters::Counts;
use nonexp_grid::SparseGrid;
use nonexp_simd::march::{
    count_many, transmittance_many,
    MarchOptions,
};
use nonexp_grid::fixtures::random_grid;
use nonexp_simd::fixtures::random_segments;
use nonexp_grid::fixtures::shell;
use nonexp_simd::camera::Camera;
use nonexp_simd::Segment;
use rayon::prelude::*;
use serde_json::{json, Map, Value};

use crate::csv_filter::{for_each_row, parse_fields, RowError};
use crate::error::UsageError;
use crate::grid_input;
use crate::measure::Method;
use nonexp_simd::fixtures::oracle;
use crate::sweep::Rng;

pub const LONG_ABOUT: &str = "\
Measure the headline speed ratios side by side in one run (a release build; takes about 10-30 s \
on a 2-core machine, --quick about a second with tiny workloads for smoke tests). Each \
comparison alternates its variants pass by pass (A B A B ...), after one untimed warm-up pass \
each, and compares the median pass times, so machine noise hits both sides alike.

  packet_vs_scalar_coherent    8-lane packet marcher (transmittance_many, one thread) vs the scalar \
single-ray marcher (transmittance_many with Lanes::Scalar), throughput ratio, one thread: shell(128), the \
400x250 default camera (100,000 rays), exact DDA, non-exponential.
  packet_vs_scalar_incoherent  the same on 100,000 random segments (endpoints uniform in \
[-0.3, 1.3]^3) through shell(128); ..._random24 on random_grid(24) (40% occupied, every voxel its \
own gamma).
  nonexp_vs_exp                cost ratio non-exponential / exponential, packet marcher, one \
thread, shell(128) camera rays (..._random24: random segments on random_grid(24), where no runs \
of equal gamma fuse).
  cores_scaling                throughput with 2 threads / 1 thread: transmittance_many in pools of 2 and 1 threads on \
rayon pools of 1 and 2 threads, shell(128) camera rays.
  inverse_vs_newton5           throughput of the core's scalar f32 inverse \
(nonexp_core::inverse::optical_depth) / Newton-5 (nonexp_core::reference::newton(y, g, 5)), \
the same 65,536 inputs (y half log-uniform in [1e-6, 1], half uniform; gamma uniform).

Also reported: segments (or evaluations) per second of every variant, voxel steps per second \
(voxel-level DDA iterations counted with count_many in an untimed pass, divided by the time), \
the raw pass times, thread counts, and the CPU features detected at run time and compiled in. \
Ratios above 1 mean the first-named variant is faster, except nonexp_vs_exp (a cost ratio). The same ratios taken from each variant's best (fastest) pass are listed too ('best_pass_ratios' in the JSON): on a loaded machine they are closer to the uncontended figures.

With --grid G --segments S.csv: time our exact transmittance over the given grid (a nonexp grid \
file, or a dense .npy/.vol imported with gamma = 1: the OpenVDB peer's input) and the segments \
(CSV x0,y0,z0,x1,y1,z1, world units; '#' and blank lines skipped), exponential with --exp: the \
scalar marcher on 1 thread, the packet marcher on 1 thread, and the packet marcher on --threads \
threads (default 2), --repeat R alternating passes each (default 20); 'parallel' is timed like the \
others (its threads idle during the other variants' passes, as the peer's do), 'parallel_warm' \
right after an untimed parallel pass (steady state: on a VM, waking idle vCPUs can cost about a \
millisecond per pass, which dominates passes of a few milliseconds). Prints per pass the voxel \
steps (DDA iterations in occupied bricks), brick steps (empty 8^3 bricks crossed whole), the \
voxels of the dense n^3 box the segments cross (an algorithm-independent count, as the peer's \
dense_voxels_crossed) and sum T, then per variant the median and best pass, segments/s and \
voxel steps/s.

Output: a table on stdout, or with --json one JSON object. Exit status 0 success; 2 bad \
arguments, a bad grid or a malformed segments file ('S.csv: line N: ...'); 1 on I/O failure.";

#[derive(Args, Debug)]
pub struct BenchArgs {
    /// Print one JSON object instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Tiny workloads (for tests): the numbers are not meaningful.
    #[arg(long)]
    pub quick: bool,
    /// Timed passes per variant (default: 21, or 20 with --grid, 3 with --quick).
    #[arg(long, value_name = "R", value_parser = clap::value_parser!(u32).range(1..=100_000))]
    pub repeat: Option<u32>,
    /// Grid for the file mode (nonexp grid file, or .npy/.vol imported with gamma = 1).
    #[arg(long, value_name = "G", requires = "segments")]
    pub grid: Option<PathBuf>,
    /// Segments CSV for the file mode (x0,y0,z0,x1,y1,z1 per line).
    #[arg(long, value_name = "S.csv", requires = "grid")]
    pub segments: Option<PathBuf>,
    /// File mode: Beer-Lambert instead of non-exponential.
    #[arg(long, requires = "grid")]
    pub exp: bool,
    /// File mode: threads of the parallel variant.
    #[arg(long, value_name = "N", default_value_t = 2, value_parser = clap::value_parser!(u32).range(1..=1024))]
    pub threads: u32,
}

fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    match s.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => s[n / 2],
        n => 0.5 * (s[n / 2 - 1] + s[n / 2]),
    }
}

fn min(v: &[f64]) -> f64 {
    v.iter().copied().fold(f64::INFINITY, f64::min)
}

/// One timed variant: a pass returns a checksum so the work cannot be optimised away.
struct Variant<'a> {
    name: &'static str,
    pass: Box<dyn FnMut() -> f64 + 'a>,
    /// Run one untimed pass right before each timed one (steady state: threads and CPUs busy).
    warm: bool,
    times: Vec<f64>,
}

impl<'a> Variant<'a> {
    fn new(name: &'static str, pass: impl FnMut() -> f64 + 'a) -> Self {
        Variant {
            name,
            pass: Box::new(pass),
            warm: false,
            times: Vec::new(),
        }
    }
    fn warm(mut self) -> Self {
        self.warm = true;
        self
    }
    fn median(&self) -> f64 {
        median(&self.times)
    }
}

/// One warm-up pass each, then `passes` rounds of A B A B ...
fn alternate(variants: &mut [Variant<'_>], passes: u32) {
    for v in variants.iter_mut() {
        black_box((v.pass)());
    }
    for _ in 0..passes {
        for v in variants.iter_mut() {
            if v.warm {
                black_box((v.pass)());
            }
            let t0 = Instant::now();
            black_box((v.pass)());
            v.times.push(t0.elapsed().as_secs_f64());
        }
    }
}

fn checksum(t: &[f32]) -> f64 {
    t.iter().map(|&x| f64::from(x)).sum()
}

fn one_pool(threads: usize) -> Result<rayon::ThreadPool> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| anyhow::anyhow!("cannot start a pool of {threads} threads: {e}"))
}

/// The JSON of one variant on `segments` items with `steps` voxel steps per pass.
fn variant_json(v: &Variant<'_>, items: usize, steps: Option<u64>, per: &str) -> Value {
    let m = v.median();
    let mut o = Map::new();
    o.insert("median_pass_s".into(), json!(m));
    o.insert("best_pass_s".into(), json!(min(&v.times)));
    o.insert(format!("{per}_per_s"), json!(items as f64 / m));
    if let Some(s) = steps {
        o.insert("voxel_steps_per_s".into(), json!(s as f64 / m));
    }
    o.insert("times_s".into(), json!(v.times));
    Value::Object(o)
}

/// A ray-set comparison: its variants, the counts and a description.
struct Case {
    key: &'static str,
    description: String,
    segments: usize,
    counts: Counts,
    /// (variant name, median s, segments/s, voxel steps/s, JSON)
    variants: Vec<(&'static str, f64, Value)>,
    /// median(second variant) / median(first variant).
    ratio: f64,
    /// The same from the best (fastest) pass of each: less sensitive to other load.
    ratio_best: f64,
}

fn case(
    key: &'static str,
    description: String,
    grid: &SparseGrid,
    segs: &[Segment],
    options: &MarchOptions,
    variants: &mut [Variant<'_>],
    passes: u32,
) -> Case {
    let counts = count_many(grid, segs, options);
    alternate(variants, passes);
    let (ratio, ratio_best) = match variants {
        [a, b, ..] => (b.median() / a.median(), min(&b.times) / min(&a.times)),
        _ => (f64::NAN, f64::NAN),
    };
    Case {
        key,
        description,
        segments: segs.len(),
        counts,
        variants: variants
            .iter()
            .map(|v| {
                (
                    v.name,
                    v.median(),
                    variant_json(v, segs.len(), Some(counts.voxel_steps), "segments"),
                )
            })
            .collect(),
        ratio,
        ratio_best,
    }
}

fn cpu_json() -> Value {
    #[cfg(any(target_arch = "x86", target_arch = "x86_64"))]
    let detected = json!({
        "avx2": std::arch::is_x86_feature_detected!("avx2"),
        "fma": std::arch::is_x86_feature_detected!("fma"),
        "avx512f": std::arch::is_x86_feature_detected!("avx512f"),
    });
    #[cfg(not(any(target_arch = "x86", target_arch = "x86_64")))]
    let detected = json!({});
    json!({
        "arch": std::env::consts::ARCH,
        "detected": detected,
        "compiled": {
            "avx2": cfg!(target_feature = "avx2"),
            "fma": cfg!(target_feature = "fma"),
            "avx512f": cfg!(target_feature = "avx512f"),
        },
    })
}

fn cpu_line(v: &Value) -> String {
    let list = |o: &Value| {
        o.as_object().map_or(String::new(), |m| {
            m.iter()
                .map(|(k, v)| {
                    format!(
                        "{k}={}",
                        if v.as_bool() == Some(true) {
                            "yes"
                        } else {
                            "no"
                        }
                    )
                })
                .collect::<Vec<_>>()
                .join(" ")
        })
    };
    format!(
        "detected {}; compiled in {}",
        list(&v["detected"]),
        list(&v["compiled"])
    )
}

/// Inputs of the inverse comparison: `y` half log-uniform in [1e-6, 1], half uniform in (0, 1];
/// `gamma` uniform in [0, 1].
fn inverse_inputs(n: usize) -> (Vec<f32>, Vec<f32>) {
    let mut rng = Rng::new(11);
    let mut y = Vec::with_capacity(n);
    let mut g = Vec::with_capacity(n);
    for i in 0..n {
        let yi = if i % 2 == 0 {
            10f64.powf(-6.0 * rng.uniform())
        } else {
            1.0 - rng.uniform()
        };
        y.push((yi as f32).clamp(f32::MIN_POSITIVE, 1.0));
        g.push(rng.uniform() as f32);
    }
    (y, g)
}

fn run_headline(args: &BenchArgs) -> Result<()> {
    let start = Instant::now();
    let quick = args.quick;
    let passes = args.repeat.unwrap_or(if quick { 3 } else { 21 });
    let (n_shell, (cw, ch), n_random, n_inverse) = if quick {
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
    let pool1 = one_pool(1)?;
    let pool2 = one_pool(2)?;

    let packet_scalar = |key, desc: String, grid: &SparseGrid, segs: &[Segment]| {
        let mut v = [
            Variant::new("packet", || {
                checksum(&transmittance_many(grid, segs, &exact.one_thread()))
            }),
            Variant::new("scalar", || {
                checksum(&transmittance_many(grid, segs, &exact.scalar().one_thread()))
            }),
        ];
        case(key, desc, grid, segs, &exact, &mut v, passes)
    };
    let shell_name = format!("shell({n_shell})");
    let mut cases = vec![
        packet_scalar(
            "packet_vs_scalar_coherent",
            format!("{shell_name}, camera {cw}x{ch}, exact non-exp, 1 thread"),
            &shell_grid,
            &cam,
        ),
        packet_scalar(
            "packet_vs_scalar_incoherent",
            format!("{shell_name}, {n_random} random segments, exact non-exp, 1 thread"),
            &shell_grid,
            &rand_shell,
        ),
        packet_scalar(
            "packet_vs_scalar_incoherent_random24",
            format!("random_grid(24), {n_random} random segments, exact non-exp, 1 thread"),
            &grid24,
            &rand24,
        ),
    ];
    let nonexp_exp = |key, desc: String, grid: &SparseGrid, segs: &[Segment]| {
        let mut v = [
            Variant::new("exp", || {
                checksum(&transmittance_many(grid, segs, &exp.one_thread()))
            }),
            Variant::new("nonexp", || {
                checksum(&transmittance_many(grid, segs, &exact.one_thread()))
            }),
        ];
        case(key, desc, grid, segs, &exact, &mut v, passes)
    };
    cases.push(nonexp_exp(
        "nonexp_vs_exp",
        format!("{shell_name}, camera {cw}x{ch}, packet marcher, 1 thread"),
        &shell_grid,
        &cam,
    ));
    cases.push(nonexp_exp(
        "nonexp_vs_exp_random24",
        format!("random_grid(24), {n_random} random segments, packet marcher, 1 thread"),
        &grid24,
        &rand24,
    ));
    {
        let (g, s) = (&shell_grid, &cam);
        let mut v = [
            Variant::new("2_threads", || {
                checksum(&pool2.install(|| transmittance_many(g, s, &exact)))
            }),
            Variant::new("1_thread", || {
                checksum(&pool1.install(|| transmittance_many(g, s, &exact)))
            }),
        ];
        cases.push(case(
            "cores_scaling",
            format!(
                "{shell_name}, camera {cw}x{ch}, transmittance_many, pools of 2 and 1 threads"
            ),
            g,
            s,
            &exact,
            &mut v,
            passes,
        ));
    }
    // The inverse: ours against Newton-5 over the same arrays.
    let (y, g) = inverse_inputs(n_inverse);
    let mut out_a = vec![0.0f32; n_inverse];
    let mut out_b = vec![0.0f32; n_inverse];
    let inv_passes = passes.max(5) * 2;
    let mut inv = [
        Variant::new("ours", || {
            Method::Ours.eval_into(black_box(&y), black_box(&g), &mut out_a);
            checksum(&out_a)
        }),
        Variant::new("newton5", || {
            Method::Newton(5).eval_into(black_box(&y), black_box(&g), &mut out_b);
            checksum(&out_b)
        }),
    ];
    alternate(&mut inv, inv_passes);
    let inverse_ratio = inv[1].median() / inv[0].median();

    let cpu = cpu_json();
    let elapsed = start.elapsed().as_secs_f64();
    let mut root = Map::new();
    for c in &cases {
        root.insert(c.key.into(), json!(c.ratio));
    }
    root.insert("inverse_vs_newton5".into(), json!(inverse_ratio));
    let mut best = Map::new();
    for c in &cases {
        best.insert(c.key.into(), json!(c.ratio_best));
    }
    best.insert(
        "inverse_vs_newton5".into(),
        json!(min(&inv[1].times) / min(&inv[0].times)),
    );
    root.insert("best_pass_ratios".into(), Value::Object(best));
    let mut detail = Map::new();
    for c in &cases {
        let mut variants = Map::new();
        for (name, _, j) in &c.variants {
            variants.insert((*name).into(), j.clone());
        }
        detail.insert(
            c.key.into(),
            json!({
                "description": c.description,
                "segments": c.segments,
                "voxel_steps_per_pass": c.counts.voxel_steps,
                "brick_steps_per_pass": c.counts.brick_steps,
                "occupied_voxels_read_per_pass": c.counts.occupied_voxels,
                "payload_bytes_per_pass": c.counts.payload_bytes,
                "variants": Value::Object(variants),
            }),
        );
    }
    let mut inv_variants = Map::new();
    for v in &inv {
        inv_variants.insert(v.name.into(), variant_json(v, n_inverse, None, "evals"));
    }
    detail.insert(
        "inverse_vs_newton5".into(),
        json!({
            "description": "scalar f32 inverse, ours vs Newton-5, y half log-uniform [1e-6,1] half uniform, gamma uniform, 1 thread",
            "inputs": n_inverse,
            "passes": inv_passes,
            "variants": Value::Object(inv_variants),
        }),
    );
    root.insert("details".into(), Value::Object(detail));
    root.insert("cpu".into(), cpu.clone());
    root.insert(
        "threads_global_pool".into(),
        json!(rayon::current_num_threads()),
    );
    root.insert(
        "available_parallelism".into(),
        json!(std::thread::available_parallelism().map_or(0, std::num::NonZeroUsize::get)),
    );
    root.insert("passes".into(), json!(passes));
    root.insert("quick".into(), json!(quick));
    root.insert("elapsed_s".into(), json!(elapsed));

    if args.json {
        say!("{}", Value::Object(root));
        return Ok(());
    }
    say!(
        "nonexp bench: ratios of median pass times, {passes} alternating passes per variant{}",
        if quick {
            " (--quick: tiny workloads, not meaningful)"
        } else {
            ""
        }
    );
    say!(
        "{:<38} {:>7} {:>7}  {:<44} workload",
        "comparison", "ratio", "(best)", "per variant (median)"
    );
    for c in &cases {
        let parts: Vec<String> = c
            .variants
            .iter()
            .map(|(name, m, _)| format!("{name} {:.2} Mseg/s", c.segments as f64 / m / 1e6))
            .collect();
        say!(
            "{:<38} {:>6.2}x {:>6.2}x  {:<44} {}",
            c.key,
            c.ratio,
            c.ratio_best,
            parts.join(", "),
            c.description
        );
    }
    say!(
        "{:<38} {:>6.2}x {:>6.2}x  {:<44} {} inputs, 1 thread",
        "inverse_vs_newton5",
        inverse_ratio,
        min(&inv[1].times) / min(&inv[0].times),
        format!(
            "ours {:.1} Meval/s, newton5 {:.1} Meval/s",
            n_inverse as f64 / inv[0].median() / 1e6,
            n_inverse as f64 / inv[1].median() / 1e6
        ),
        n_inverse
    );
    say!();
    say!("voxel steps per second (steps from count_many, untimed):");
    for c in &cases {
        let parts: Vec<String> = c
            .variants
            .iter()
            .map(|(name, m, _)| format!("{name} {:.1} M", c.counts.voxel_steps as f64 / m / 1e6))
            .collect();
        say!(
            "  {:<36} {} voxel + {} brick steps per pass: {}",
            c.key,
            c.counts.voxel_steps,
            c.counts.brick_steps,
            parts.join(", ")
        );
    }
    say!();
    say!("cpu: {}", cpu_line(&cpu));
    say!(
        "threads: global pool {}, available parallelism {}; measured in {elapsed:.1} s",
        rayon::current_num_threads(),
        std::thread::available_parallelism().map_or(0, std::num::NonZeroUsize::get)
    );
    Ok(())
}

/// Reads `x0,y0,z0,x1,y1,z1` rows.
fn read_segments(path: &std::path::Path) -> Result<Vec<Segment>> {
    const FIELDS: [&str; 6] = ["x0", "y0", "z0", "x1", "y1", "z1"];
    if !path.is_file() {
        return Err(UsageError(format!(
            "error: {}: no such file (--segments)",
            path.display()
        ))
        .into());
    }
    let file = File::open(path).with_context(|| format!("opening {}", path.display()))?;
    let mut input = BufReader::new(file);
    let mut segs = Vec::new();
    let mut values: Vec<f32> = Vec::with_capacity(6);
    let r = for_each_row(&mut input, |line, text| {
        parse_fields(text, &FIELDS, line, &mut values)?;
        let mut s = [0.0f32; 6];
        for (a, b) in s.iter_mut().zip(&values) {
            *a = *b;
        }
        segs.push(Segment::from(s));
        Ok(())
    });
    match r {
        Ok(()) => Ok(segs),
        Err(RowError::Input { line, message }) => {
            Err(UsageError(format!("error: {}: line {line}: {message}", path.display())).into())
        }
        Err(RowError::Io(e)) => {
            Err(anyhow::Error::new(e).context(format!("reading {}", path.display())))
        }
    }
}

fn run_files(
    args: &BenchArgs,
    grid_path: &std::path::Path,
    seg_path: &std::path::Path,
) -> Result<()> {
    let grid = grid_input::load(grid_path, "--grid")?;
    let segs = read_segments(seg_path)?;
    let passes = args.repeat.unwrap_or(if args.quick { 3 } else { 20 });
    let options = if args.exp {
        MarchOptions::exact().exponential()
    } else {
        MarchOptions::exact()
    };
    let threads = args.threads as usize;
    let pool = one_pool(threads)?;
    // Untimed: counts, the dense crossings, sum T and the packet/scalar agreement.
    let counts = count_many(&grid, &segs, &options);
    let crossed: u64 = segs
        .par_iter()
        .map_init(Vec::new, |scratch, s| {
            let mut c = 0u64;
            oracle::pieces(&grid, s, scratch, |_, _| c += 1);
            c
        })
        .sum();
    let packet = transmittance_many(&grid, &segs, &options.one_thread());
    let scalar = transmittance_many(&grid, &segs, &options.scalar().one_thread());
    let parallel = pool.install(|| transmittance_many(&grid, &segs, &options));
    let max_diff = packet
        .iter()
        .zip(&scalar)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0f32, f32::max);
    let parallel_matches = parallel
        .iter()
        .zip(&packet)
        .all(|(a, b)| a.to_bits() == b.to_bits());
    let sum_t = checksum(&packet);
    let (g, s) = (&grid, &segs);
    let mut v = [
        Variant::new("scalar", || {
            checksum(&transmittance_many(g, s, &options.scalar().one_thread()))
        }),
        Variant::new("packet", || {
            checksum(&transmittance_many(g, s, &options.one_thread()))
        }),
        Variant::new("parallel", || {
            checksum(&pool.install(|| transmittance_many(g, s, &options)))
        }),
        Variant::new("parallel_warm", || {
            checksum(&pool.install(|| transmittance_many(g, s, &options)))
        })
        .warm(),
    ];
    alternate(&mut v, passes);
    let n = segs.len();
    let model = if args.exp {
        "exponential"
    } else {
        "non-exponential"
    };
    if args.json {
        let mut variants = Map::new();
        for (var, th) in v.iter().zip([1, 1, threads, threads]) {
            let mut j = variant_json(var, n, Some(counts.voxel_steps), "segments");
            if let Value::Object(o) = &mut j {
                o.insert("threads".into(), json!(th));
                o.insert(
                    "dda_steps_per_s".into(),
                    json!(counts.steps() as f64 / var.median()),
                );
                o.insert(
                    "dense_voxels_crossed_per_s".into(),
                    json!(crossed as f64 / var.median()),
                );
            }
            variants.insert(var.name.into(), j);
        }
        let j = json!({
            "grid": grid_path.display().to_string(),
            "segments_file": seg_path.display().to_string(),
            "resolution": grid.resolution(),
            "occupied_voxels": grid.occupied_voxels(),
            "segments": n,
            "model": model,
            "passes": passes,
            "voxel_steps_per_pass": counts.voxel_steps,
            "brick_steps_per_pass": counts.brick_steps,
            "dense_voxels_crossed": crossed,
            "sum_t": sum_t,
            "max_abs_packet_minus_scalar": max_diff,
            "parallel_matches_serial": parallel_matches,
            "variants": Value::Object(variants),
            "cpu": cpu_json(),
        });
        say!("{j}");
        return Ok(());
    }
    say!(
        "grid={} n={} occupied_voxels={} segments={n} repeat={passes} model=exact-dda-{model}",
        grid_path.display(),
        grid.resolution(),
        grid.occupied_voxels()
    );
    say!(
        "per_pass: voxel_steps={} brick_steps={} dense_voxels_crossed={crossed} sum_T={sum_t:.8} max|packet-scalar|={max_diff:e} parallel_matches_serial={}",
        counts.voxel_steps,
        counts.brick_steps,
        u8::from(parallel_matches)
    );
    for (var, th) in v.iter().zip([1, 1, threads, threads]) {
        let m = var.median();
        say!(
            "{:<8} threads={th} median_pass_s={m:.6} best_pass_s={:.6} segments_per_s={:.4e} voxel_steps_per_s={:.4e} dda_steps_per_s={:.4e} dense_crossings_per_s={:.4e}",
            var.name,
            min(&var.times),
            n as f64 / m,
            counts.voxel_steps as f64 / m,
            counts.steps() as f64 / m,
            crossed as f64 / m
        );
    }
    Ok(())
}

pub fn run(args: &BenchArgs) -> Result<()> {
    match (&args.grid, &args.segments) {
        (Some(g), Some(s)) => run_files(args, g, s),
        _ => run_headline(args),
    }
}
