//! `nonexp compare A.exr B.exr [--json] [-o diff.png] [--montage]`: how far apart, and where.

use std::path::{Path, PathBuf};

use anyhow::{bail, Result};
use clap::Args;
use nonexp_render::image::{Difference, Image, Provenance};
use serde_json::json;

use crate::atomic;
use crate::chart::inverse::check_png_path;
use crate::chart::montage::{self, number};
use crate::error::UsageError;

/// The pictures are described in the help's epilogue, [`montage::HELP`].
pub const LONG_ABOUT: &str = "\
MSE, RMSE and max |A - B| of linear RGB OpenEXR images (R, G, B, or one Y channel read as grey) \
over every pixel and channel; values where either image is NaN or inf are left out and counted \
(non_finite). Prints a line per comparison, or with --json one object: a, b, width, height, mse, \
rmse, max_abs, non_finite (B against A); with -o, 'output' (path, width, height, colour scale); \
with --montage, 'images' (path, label and the four numbers of each image against the first). \
When two images say which camera made them (the nonexpCamera attribute 'nonexp render' and \
'render-transmittance' write) and the cameras differ, a warning says so, and why when a grid \
that keeps no scene bounds was framed by its voxels rather than by its mesh.

-o diff.png draws the difference image of A and B. --montage IMAGES... -o FILE.png draws the \
images side by side over their differences to the first, the reference: 'mesh exp nonexp' gives \
mesh | exp | nonexp over the differences of exp and nonexp to mesh. Labels: the file stems, or \
--labels. How the pictures are drawn is described after the options.

Exit status: 0 success; 2 bad arguments or input (fewer than two images, more than two without \
--montage, --montage without -o, -o not .png or an input, a missing or invalid EXR, sizes that \
differ: the message names the file); 1 if the PNG cannot be written.";

#[derive(Args, Debug)]
pub struct CompareArgs {
    /// The images, A then B (with --montage, the reference then the others).
    #[arg(value_name = "IMAGE.exr", required = true)]
    pub images: Vec<PathBuf>,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
    /// The PNG to draw: the difference image, or the montage with --montage.
    #[arg(short, long, value_name = "FILE.png")]
    pub output: Option<PathBuf>,
    /// Draw all the images and their differences to the first into one PNG (-o).
    #[arg(long)]
    pub montage: bool,
    /// A label per image, comma-separated (default: the file stems).
    #[arg(long, value_name = "L1,L2,...", value_delimiter = ',')]
    pub labels: Option<Vec<String>>,
}

/// Checks the arguments and files, then reads the images; all failures are usage errors.
fn load(args: &CompareArgs) -> Result<(Vec<String>, Vec<Image>)> {
    let n = args.images.len();
    if n < 2 || (n > 2 && !args.montage) {
        bail!(UsageError(format!("error: compare takes 2 images (more with --montage), got {n}")));
    }
    if args.montage && args.output.is_none() {
        bail!(UsageError("error: --montage needs -o FILE.png".into()));
    }
    let outputs: Vec<(&str, &Path)> = args.output.iter().map(|o| ("-o", o.as_path())).collect();
    outputs.iter().try_for_each(|(_, o)| check_png_path(o))?;
    let inputs: Vec<(&str, &Path)> = args.images.iter().map(|p| ("input", p.as_path())).collect();
    atomic::check_paths(&inputs, &outputs)?;
    let stem = |p: &PathBuf| p.file_stem().map_or(String::new(), |s| s.to_string_lossy().into());
    let labels = args.labels.clone().unwrap_or_else(|| args.images.iter().map(stem).collect());
    if labels.len() != n {
        bail!(UsageError(format!("error: --labels: {} labels for {n} images", labels.len())));
    }
    let loaded = args
        .images
        .iter()
        .map(|p| Image::load_with_provenance(p).map_err(|e| UsageError(format!("error: {e}"))));
    let loaded = loaded.collect::<Result<Vec<(Image, usize, Provenance)>, UsageError>>()?;
    let first = args.images[0].display().to_string();
    for (path, (_, channels, provenance)) in args.images.iter().zip(&loaded).skip(1) {
        let other = path.display().to_string();
        if let Some(why) = loaded[0].2.camera_difference(&first, provenance, &other) {
            eprintln!("warning: {why}");
        }
        if *channels != loaded[0].1 {
            let kind =
                |c: usize| if c == 1 { "one channel (Y)" } else { "three channels (R, G, B)" };
            eprintln!(
                "warning: {} has {} and {} has {}: the Y values are compared with each of R, G and B",
                args.images[0].display(),
                kind(loaded[0].1),
                path.display(),
                kind(*channels)
            );
        }
    }
    let images: Vec<Image> = loaded.into_iter().map(|(image, _, _)| image).collect();
    montage::check_sizes(args.images.iter().map(|p| p.display()).zip(&images))?;
    Ok((labels, images))
}

/// `fields` with the four numbers of `d` added.
fn numbers(d: &Difference, mut fields: serde_json::Value) -> serde_json::Value {
    (fields["mse"], fields["rmse"]) = (json!(d.mse), json!(d.rmse));
    (fields["max_abs"], fields["non_finite"]) = (json!(d.max_abs), json!(d.non_finite));
    fields
}

pub fn run(args: &CompareArgs) -> Result<()> {
    let (labels, images) = load(args)?;
    let entries: Vec<(&str, &Image)> = labels.iter().map(String::as_str).zip(&images).collect();
    let report = match &args.output {
        Some(o) if args.montage => Some(montage::montage(&entries, o)?),
        Some(o) => Some(montage::difference_png(entries[0], entries[1], o)?),
        None => None,
    };
    let computed = || images[1..].iter().filter_map(|b| b.difference(&images[0])).collect();
    let differences: Vec<_> = report.as_ref().map_or_else(computed, |r| r.differences.clone());
    if args.json {
        let (p, (w, h)) = (&args.images, (images[0].width, images[0].height));
        let mut out =
            numbers(&differences[0], json!({"a": p[0], "b": p[1], "width": w, "height": h}));
        if args.montage {
            let each = p.iter().zip(&labels).skip(1).zip(&differences);
            out["images"] =
                each.map(|((p, l), d)| numbers(d, json!({"path": p, "label": l}))).collect();
        }
        if let (Some(r), Some(o)) = (&report, &args.output) {
            out["output"] =
                json!({"path": o, "width": r.width, "height": r.height, "scale": r.scale});
        }
        say!("{out}");
        return Ok(());
    }
    for (label, d) in labels[1..].iter().zip(&differences) {
        let (mse, rmse, max, n, a) = (d.mse, d.rmse, d.max_abs, d.non_finite, &labels[0]);
        say!("{label} vs {a}: mse {mse:.5e}  rmse {rmse:.5e}  max_abs {max:.5e}  non_finite {n}");
    }
    if let (Some(r), Some(o)) = (&report, &args.output) {
        let (w, h, top) = (r.width, r.height, number(r.scale));
        say!("wrote {} ({w}x{h}, colour scale 0 to {top})", o.display());
    }
    Ok(())
}
