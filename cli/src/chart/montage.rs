//! Pictures of how linear RGB images differ, as PNG: a false-colour difference image of two
//! images, and a labelled montage of several (their previews in one row, their differences to
//! the first in the row below, one colour scale and bar for all). `nonexp compare` draws them
//! from files; other commands call [`montage`] and [`difference_png`] with images in memory.
//!
//! The picture is drawn into an RGB buffer: tiles are copied in pixel by pixel, then the text
//! and the colour bar are drawn over the buffer with plotters in the embedded font.

use std::path::Path;

use anyhow::Result;
use nonexp_render::image::{srgb8, Difference, Image};
use plotters::prelude::*;

use crate::atomic;
use crate::chart::{text, Area};
use crate::error::UsageError;
use crate::font;

/// What the pictures show, for the `--help` of the commands that draw them.
pub const HELP: &str = "\
Difference images: per pixel, the mean over R, G and B of |image - reference| (linear values), \
in the viridis colour map (dark purple 0, yellow at the top of the scale), linear from 0 to the \
top. The top is the 99th percentile (nearest rank) of the per-pixel values of all difference \
images drawn together, or their maximum if that percentile is 0, or 1 if no pixel differs; \
values above it are drawn in the top colour, so that a few outliers (path-tracing fireflies) do \
not wash out the rest. Pixels where either image is NaN or infinite are drawn red. The colour \
bar under the images is labelled with the scale's values and says what its top is.

Previews: each channel clamped to [0, 1] and put through the sRGB curve (NaN black).

Tile size: an image whose longer side L is under 256 pixels is magnified k = ceil(256 / L) \
times (each pixel a k x k block); one with L over 768 is reduced by d = ceil(L / 768) (each \
d x d block averaged, a block holding a NaN or inf drawn as such); others are drawn 1:1. \
Layout, in pixels, for tiles of TW x TH: a pad P = 16 around and between everything, a label \
band of 30 above each tile, a colour bar band of 110 at the bottom. Montage of N images: N \
columns of width C = max(TW, 240), each tile centred in its column; row 1 the previews labelled \
with their labels, row 2 the differences of images 2..N to image 1, labelled with their MSE (the \
cell under image 1 names the reference); PNG size (P + N (C + P)) x (P + 2 (30 + TH + P) + 110). \
Difference image of A and B: one tile centred in a body of width B = max(TW, 560), labelled \
with the MSE, RMSE and max; PNG size (B + 2 P) x (P + 30 + TH + P + 110).";

/// Space around and between tiles, pixels.
pub const PAD: u32 = 16;
/// Height of the text band above each tile.
pub const LABEL: u32 = 30;
/// Height of the colour bar band at the bottom.
pub const BAR: u32 = 110;
/// Narrowest column of a montage.
pub const MIN_COLUMN: u32 = 240;
/// Narrowest body of a difference image.
pub const MIN_BODY: u32 = 560;
/// Images with a longer side under this are magnified to reach it.
pub const SMALL: u32 = 256;
/// Images with a longer side over this are reduced to fit in it.
pub const LARGE: u32 = 768;
/// Percentile of the per-pixel differences at the top of the colour scale.
pub const TOP_PERCENTILE: f64 = 99.0;
/// Colour of the pixels where either image is NaN or infinite.
pub const NON_FINITE: RGBColor = RGBColor(255, 0, 0);

/// What was drawn.
#[derive(Clone, Debug, PartialEq)]
pub struct MontageReport {
    /// Size of the PNG.
    pub width: u32,
    pub height: u32,
    /// The value at the top of the colour scale (a per-pixel mean |difference|).
    pub scale: f64,
    /// Each image after the first against the first, in order, over all pixels and channels.
    pub differences: Vec<Difference>,
}

/// Draws the montage of `entries` (label, image), the first being the reference, and writes it
/// to `out` as PNG (atomically, parent directories created).
///
/// Errors: fewer than two entries, an empty image, or sizes that differ are [`UsageError`]s
/// naming the labels; a failed write is not.
pub fn montage(entries: &[(&str, &Image)], out: &Path) -> Result<MontageReport> {
    let (png, report) = render_montage(entries)?;
    atomic::write(out, &png)?;
    Ok(report)
}

/// Draws the difference image of `a` and `b` (label, image) and writes it to `out` as PNG
/// (atomically, parent directories created). Errors as for [`montage`].
pub fn difference_png(a: (&str, &Image), b: (&str, &Image), out: &Path) -> Result<MontageReport> {
    let (png, report) = render_difference(a, b)?;
    atomic::write(out, &png)?;
    Ok(report)
}

/// The PNG bytes of [`montage`].
pub fn render_montage(entries: &[(&str, &Image)]) -> Result<(Vec<u8>, MontageReport)> {
    let p = Prepared::new(entries)?;
    let (tw, th) = p.tile;
    let column = tw.max(MIN_COLUMN);
    let n = entries.len() as u32;
    let row = LABEL + th + PAD;
    let mut canvas = Canvas::new(PAD + n * (column + PAD), PAD + 2 * row + BAR);
    let col_x = |i: u32| PAD + i * (column + PAD);
    let tile_x = |i: u32| col_x(i) + (column - tw) / 2;
    for (i, (_, image)) in (0..n).zip(entries) {
        canvas.blit((tile_x(i), PAD + LABEL), p.tile, &p.preview(image));
    }
    for (i, map) in (1..n).zip(&p.maps) {
        canvas.blit((tile_x(i), PAD + row + LABEL), p.tile, &p.false_colour(map));
    }
    let (width, height) = (canvas.width, canvas.height);
    let reference = entries.first().map_or("", |e| e.0);
    canvas.draw(|root| {
        for (i, (label, _)) in (0..n).zip(entries) {
            let text = if i == 0 { format!("{label} (reference)") } else { (*label).to_string() };
            centred(root, &text, (col_x(i), PAD), column)?;
        }
        centred(root, &format!("difference to {reference}:"), (col_x(0), PAD + row), column)?;
        for ((i, (label, _)), d) in (1..n).zip(&entries[1..]).zip(&p.differences) {
            let text = format!("{label}: MSE {}", number(d.mse));
            centred(root, &text, (col_x(i), PAD + row), column)?;
        }
        let origin = (PAD, PAD + 2 * row);
        colour_bar(root, origin, width - 2 * PAD, &p, &format!("|image − {reference}|"))
    })?;
    let png = canvas.png()?;
    Ok((png, MontageReport { width, height, scale: p.scale, differences: p.differences }))
}

/// The PNG bytes of [`difference_png`].
pub fn render_difference(a: (&str, &Image), b: (&str, &Image)) -> Result<(Vec<u8>, MontageReport)> {
    let p = Prepared::new(&[a, b])?;
    let (tw, th) = p.tile;
    let body = tw.max(MIN_BODY);
    let mut canvas = Canvas::new(body + 2 * PAD, PAD + LABEL + th + PAD + BAR);
    if let Some(map) = p.maps.first() {
        canvas.blit((PAD + (body - tw) / 2, PAD + LABEL), p.tile, &p.false_colour(map));
    }
    let (width, height) = (canvas.width, canvas.height);
    canvas.draw(|root| {
        if let Some(d) = p.differences.first() {
            let text = format!(
                "{} vs {}: MSE {}, RMSE {}, max {}",
                b.0,
                a.0,
                number(d.mse),
                number(d.rmse),
                number(d.max_abs)
            );
            centred(root, &text, (PAD, PAD), body)?;
        }
        let origin = (PAD, PAD + LABEL + th + PAD);
        colour_bar(root, origin, body, &p, &format!("|{} − {}|", b.0, a.0))
    })?;
    let png = canvas.png()?;
    Ok((png, MontageReport { width, height, scale: p.scale, differences: p.differences }))
}

/// Checks that every image of `entries` (name, image) has the size of the first; the error (a
/// [`UsageError`]) names both images and sizes.
pub fn check_sizes<'a, N: std::fmt::Display>(
    entries: impl IntoIterator<Item = (N, &'a Image)>,
) -> Result<()> {
    let mut entries = entries.into_iter();
    let Some((first, a)) = entries.next() else { return Ok(()) };
    for (name, b) in entries {
        if (b.width, b.height) != (a.width, a.height) {
            return Err(UsageError(format!(
                "error: {name} is {}x{} but {first} is {}x{}: the images must have the same size",
                b.width, b.height, a.width, a.height
            ))
            .into());
        }
    }
    Ok(())
}

/// How image pixels map to tile pixels.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Zoom {
    /// Each image pixel drawn as a k x k block.
    In(u32),
    /// Each d x d block of image pixels averaged into one.
    Out(u32),
}

impl Zoom {
    fn for_size(width: u32, height: u32) -> Zoom {
        let long = width.max(height);
        if long < SMALL {
            Zoom::In(SMALL.div_ceil(long))
        } else if long > LARGE {
            Zoom::Out(long.div_ceil(LARGE))
        } else {
            Zoom::In(1)
        }
    }

    fn tile(self, width: u32, height: u32) -> (u32, u32) {
        match self {
            Zoom::In(k) => (width * k, height * k),
            Zoom::Out(d) => (width.div_ceil(d), height.div_ceil(d)),
        }
    }
}

/// The images' common size, their difference maps and the colour scale.
struct Prepared {
    size: (u32, u32),
    zoom: Zoom,
    tile: (u32, u32),
    /// Per pixel of image 2.., the mean over channels of |image - reference| (NaN if non-finite).
    maps: Vec<Vec<[f32; 1]>>,
    differences: Vec<Difference>,
    scale: f64,
    /// Largest finite per-pixel value of any map.
    max: f64,
    non_finite: bool,
}

impl Prepared {
    fn new(entries: &[(&str, &Image)]) -> Result<Prepared> {
        let usage = |m: String| -> anyhow::Error { UsageError(m).into() };
        let [(ref_label, reference), _, ..] = entries else {
            return Err(usage(format!("error: need two images or more, got {}", entries.len())));
        };
        let rest = &entries[1..];
        let size = (reference.width, reference.height);
        if size.0 == 0 || size.1 == 0 {
            return Err(usage(format!("error: {ref_label} is empty ({}x{})", size.0, size.1)));
        }
        check_sizes(entries.iter().copied())?;
        let differences = rest.iter().filter_map(|(_, image)| image.difference(reference));
        let differences: Vec<Difference> = differences.collect();
        let maps: Vec<_> = rest.iter().map(|(_, image)| difference_map(image, reference)).collect();
        let (scale, max) = colour_scale(&maps);
        let zoom = Zoom::for_size(size.0, size.1);
        let non_finite = differences.iter().any(|d| d.non_finite > 0);
        Ok(Prepared {
            size,
            zoom,
            tile: zoom.tile(size.0, size.1),
            maps,
            differences,
            scale,
            max,
            non_finite,
        })
    }

    fn preview(&self, image: &Image) -> Vec<[u8; 3]> {
        let tile = resample(&image.pixels, self.size, self.zoom);
        tile.iter().map(|p| p.map(srgb8)).collect()
    }

    fn false_colour(&self, map: &[[f32; 1]]) -> Vec<[u8; 3]> {
        let tile = resample(map, self.size, self.zoom);
        tile.iter().map(|&[v]| false_colour(v, self.scale)).collect()
    }
}

/// Per pixel, the mean over R, G, B of |a - b|; NaN where any channel of either is not finite.
fn difference_map(a: &Image, b: &Image) -> Vec<[f32; 1]> {
    let pixel = |p: &[f32; 3], q: &[f32; 3]| {
        if p.iter().chain(q).all(|v| v.is_finite()) {
            let sum: f64 =
                p.iter().zip(q).map(|(&x, &y)| (f64::from(x) - f64::from(y)).abs()).sum();
            [(sum / 3.0) as f32]
        } else {
            [f32::NAN]
        }
    };
    a.pixels.iter().zip(&b.pixels).map(|(p, q)| pixel(p, q)).collect()
}

/// The top of the colour scale and the largest finite value over `maps` (see [`HELP`]).
fn colour_scale(maps: &[Vec<[f32; 1]>]) -> (f64, f64) {
    let mut values: Vec<f32> =
        maps.iter().flatten().map(|v| v[0]).filter(|v| v.is_finite()).collect();
    let max = values.iter().fold(0.0f32, |m, &v| m.max(v));
    if values.is_empty() || max == 0.0 {
        return (1.0, 0.0);
    }
    let rank =
        ((TOP_PERCENTILE / 100.0 * values.len() as f64).ceil() as usize).clamp(1, values.len());
    let (_, &mut top, _) = values.select_nth_unstable_by(rank - 1, f32::total_cmp);
    let top = if top > 0.0 { top } else { max };
    (f64::from(top), f64::from(max))
}

/// The viridis colour of `v` on a linear scale from 0 to `top`; [`NON_FINITE`] for NaN or inf.
fn false_colour(v: f32, top: f64) -> [u8; 3] {
    if !v.is_finite() {
        return [NON_FINITE.0, NON_FINITE.1, NON_FINITE.2];
    }
    let t = (f64::from(v) / top).clamp(0.0, 1.0);
    let c: RGBColor = ViridisRGB.get_color_normalized(t, 0.0, 1.0);
    [c.0, c.1, c.2]
}

/// `pixels` (row-major, `size`) zoomed; reduced blocks are averaged, NaN and inf spreading.
fn resample<const N: usize>(pixels: &[[f32; N]], size: (u32, u32), zoom: Zoom) -> Vec<[f32; N]> {
    let (w, h) = (size.0 as usize, size.1 as usize);
    let (tw, th) = zoom.tile(size.0, size.1);
    let mut out = Vec::with_capacity(tw as usize * th as usize);
    for ty in 0..th as usize {
        for tx in 0..tw as usize {
            out.push(match zoom {
                Zoom::In(k) => pixels[ty / k as usize * w + tx / k as usize],
                Zoom::Out(d) => {
                    let d = d as usize;
                    let (ys, xs) = (ty * d..((ty + 1) * d).min(h), tx * d..((tx + 1) * d).min(w));
                    let mut sum = [0.0f64; N];
                    for y in ys.clone() {
                        for p in &pixels[y * w + xs.start..y * w + xs.end] {
                            for (s, &c) in sum.iter_mut().zip(p) {
                                *s += f64::from(c);
                            }
                        }
                    }
                    let count = (ys.len() * xs.len()) as f64;
                    sum.map(|s| (s / count) as f32)
                }
            });
        }
    }
    out
}

/// An RGB buffer being drawn.
struct Canvas {
    width: u32,
    height: u32,
    rgb: Vec<u8>,
}

impl Canvas {
    fn new(width: u32, height: u32) -> Canvas {
        Canvas { width, height, rgb: vec![255; width as usize * height as usize * 3] }
    }

    /// Copies a tile of `size` in with its top-left corner at `at`.
    fn blit(&mut self, at: (u32, u32), size: (u32, u32), pixels: &[[u8; 3]]) {
        debug_assert!(at.0 + size.0 <= self.width && at.1 + size.1 <= self.height);
        let (w, x0) = (self.width as usize, at.0 as usize);
        for (y, row) in pixels.chunks_exact(size.0 as usize).enumerate() {
            let start = ((at.1 as usize + y) * w + x0) * 3;
            for (dst, src) in self.rgb[start..start + row.len() * 3].chunks_exact_mut(3).zip(row) {
                dst.copy_from_slice(src);
            }
        }
    }

    /// Draws over the buffer with plotters (text, the colour bar).
    fn draw(&mut self, f: impl FnOnce(&Area) -> Result<()>) -> Result<()> {
        font::register()?;
        let root = BitMapBackend::with_buffer(&mut self.rgb, (self.width, self.height))
            .into_drawing_area();
        f(&root)?;
        root.present()?;
        Ok(())
    }

    fn png(&self) -> Result<Vec<u8>> {
        super::rgb_png(self.width, self.height, &self.rgb)
    }
}

/// Draws `s` centred in a band `width` wide starting at `at`, cut short with '…' to fit.
fn centred(area: &Area, s: &str, at: (u32, u32), width: u32) -> Result<()> {
    let style = text(18);
    let mut shown = s.to_string();
    let mut size = area.estimate_text_size(&shown, &style)?;
    let mut chars: Vec<char> = s.chars().collect();
    while size.0 > width && !chars.is_empty() {
        chars.pop();
        shown = chars.iter().collect::<String>() + "…";
        size = area.estimate_text_size(&shown, &style)?;
    }
    let x = at.0 as i32 + (width as i32 - size.0 as i32) / 2;
    area.draw_text(&shown, &style, (x, at.1 as i32 + 6))?;
    Ok(())
}

/// Draws the colour bar band: the bar `width` wide, its ticks and the caption naming `what`.
fn colour_bar(area: &Area, at: (u32, u32), width: u32, p: &Prepared, what: &str) -> Result<()> {
    let (x0, y0) = (at.0 as i32, at.1 as i32);
    let (top, bottom) = (y0 + 4, y0 + 28);
    let span = f64::from(width.saturating_sub(1).max(1));
    for i in 0..width as i32 {
        let [r, g, b] = false_colour((f64::from(i) / span * p.scale) as f32, p.scale);
        area.draw(&PathElement::new(vec![(x0 + i, top), (x0 + i, bottom)], RGBColor(r, g, b)))?;
    }
    area.draw(&Rectangle::new([(x0, top), (x0 + width as i32 - 1, bottom)], BLACK))?;
    let tick_style = text(14);
    // Round ticks, and the top itself at the right end when it is not one of them.
    let mut values = ticks(p.scale);
    let last = values.last().map_or(0.0, |v| v / p.scale * span);
    if span - last > 60.0 {
        values.push(p.scale);
    }
    for v in values {
        let x = x0 + (v / p.scale * span).round() as i32;
        area.draw(&PathElement::new(vec![(x, bottom), (x, bottom + 5)], BLACK))?;
        let label = number(v);
        let w = area.estimate_text_size(&label, &tick_style)?.0 as i32;
        let lx = (x - w / 2).clamp(x0, x0 + width as i32 - w);
        area.draw_text(&label, &tick_style, (lx, bottom + 8))?;
    }
    let range = if p.max == 0.0 {
        "no pixel differs: every difference is 0".to_string()
    } else if p.scale < p.max {
        format!(
            "top {} = 99th percentile (max {}): above it, the top colour",
            number(p.scale),
            number(p.max)
        )
    } else {
        format!("top {} = the largest value", number(p.scale))
    };
    let non_finite = if p.non_finite { "; red: NaN or inf" } else { "" };
    let lines = [
        format!("colour: per pixel, mean over R, G, B of {what}, linear scale"),
        range + non_finite,
    ];
    let style = text(15).color(&RGBColor(40, 40, 40));
    for (line, y) in lines.iter().zip([y0 + 50, y0 + 72]) {
        area.draw_text(line, &style, (x0, y))?;
    }
    Ok(())
}

/// Round values from 0 to `top`: multiples of 1, 2 or 5 x 10^k, three to six of them.
fn ticks(top: f64) -> Vec<f64> {
    let raw = top / 5.0;
    let magnitude = 10f64.powf(raw.log10().floor());
    let step =
        [1.0, 2.0, 5.0, 10.0].iter().map(|m| m * magnitude).find(|s| *s >= raw).unwrap_or(raw);
    (0..=8).map(|k| f64::from(k) * step).take_while(|v| *v <= top * (1.0 + 1e-9)).collect()
}

/// `v` to three significant digits, trailing zeros dropped, with an exponent outside [1e-3, 1e4).
#[must_use]
pub fn number(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let e = v.abs().log10().floor() as i32;
    if (-3..4).contains(&e) {
        let decimals = (2 - e).max(0) as usize;
        trim(&format!("{v:.decimals$}"))
    } else {
        let s = format!("{v:.2e}");
        let (mantissa, exponent) = s.split_once('e').unwrap_or((&s, "0"));
        format!("{}e{exponent}", trim(mantissa))
    }
}

fn trim(s: &str) -> String {
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s.to_string()
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn numbers() {
        assert_eq!(number(0.0), "0");
        assert_eq!(number(0.25), "0.25");
        assert_eq!(number(0.020_000_1), "0.02");
        assert_eq!(number(1.0), "1");
        assert_eq!(number(123.456), "123");
        assert_eq!(number(1.25e-5), "1.25e-5");
        assert_eq!(number(2e-7), "2e-7");
        assert_eq!(number(12345.0), "1.23e4");
    }

    #[test]
    fn round_ticks() {
        let labels = |top| ticks(top).into_iter().map(number).collect::<Vec<_>>().join(" ");
        assert_eq!(labels(1.0), "0 0.2 0.4 0.6 0.8 1");
        assert_eq!(labels(0.083), "0 0.02 0.04 0.06 0.08");
        assert_eq!(labels(0.3), "0 0.1 0.2 0.3");
        assert_eq!(labels(7e-6), "0 2e-6 4e-6 6e-6");
    }

    #[test]
    fn zoom_rule() {
        assert_eq!(Zoom::for_size(4, 2), Zoom::In(64));
        assert_eq!(Zoom::for_size(400, 250), Zoom::In(1));
        assert_eq!(Zoom::for_size(1000, 10), Zoom::Out(2));
        assert_eq!(Zoom::Out(2).tile(1001, 11), (501, 6));
    }

    #[test]
    fn reduced_blocks_average_and_spread_nan() {
        let pixels = [[1.0f32], [3.0], [f32::NAN], [5.0]];
        assert_eq!(resample(&pixels[..2], (2, 1), Zoom::Out(2)), vec![[2.0]]);
        assert!(resample(&pixels, (2, 2), Zoom::Out(2))[0][0].is_nan());
        assert_eq!(resample(&pixels[..1], (1, 1), Zoom::In(2)), vec![[1.0]; 4]);
    }

    #[test]
    fn scale_is_the_99th_percentile() {
        // 200 values: 1..=200 / 100; nearest rank 198 -> 1.98.
        let map: Vec<[f32; 1]> = (1..=200).map(|i| [i as f32 / 100.0]).collect();
        let (top, max) = colour_scale(&[map]);
        assert!((top - 1.98).abs() < 1e-6 && (max - 2.0).abs() < 1e-6, "{top} {max}");
        // One pixel in 1000 differs: the percentile is 0, the maximum is used.
        let mut sparse = vec![[0.0f32]; 1000];
        sparse[3] = [0.5];
        assert_eq!(colour_scale(&[sparse]), (0.5, 0.5));
        assert_eq!(colour_scale(&[vec![[0.0]; 4]]), (1.0, 0.0));
    }
}
