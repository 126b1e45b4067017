//! PLY (ASCII and binary), the format of Mitsuba's scenes: a `vertex` element with `x`, `y`,
//! `z` and optional `red`, `green`, `blue`, and a `face` element of index lists (polygons are
//! fanned into triangles). `ply-rs-bw` parses.
//!
//! 8-bit vertex colours are read as sRGB, as 8-bit texture colours are; floating-point ones as
//! linear.

use std::path::Path;

use ply_rs_bw::parser::Parser;
use ply_rs_bw::ply::{DefaultElement, Property};

use super::texture::srgb_to_linear;
use super::{limits, read_input, Mesh, Note, Shading, DEFAULT_COLOUR};
use crate::error::{Error, Result};

/// A scalar property as `f64`, if it is one.
fn scalar(p: &Property) -> Option<f64> {
    Some(match *p {
        Property::Char(v) => f64::from(v),
        Property::UChar(v) => f64::from(v),
        Property::Short(v) => f64::from(v),
        Property::UShort(v) => f64::from(v),
        Property::Int(v) => f64::from(v),
        Property::UInt(v) => f64::from(v),
        Property::Float(v) => f64::from(v),
        Property::Double(v) => v,
        _ => return None,
    })
}

/// A colour channel in linear `[0, 1]`: 8-bit through the sRGB curve, other integers scaled to
/// their range, floats as they are.
fn channel(p: &Property) -> Option<f32> {
    let linear = match *p {
        Property::UChar(v) => srgb_to_linear(f32::from(v) / 255.0),
        Property::UShort(v) => f32::from(v) / 65535.0,
        Property::Float(v) => v,
        Property::Double(v) => v as f32,
        _ => return None,
    };
    Some(if linear.is_finite() { linear.clamp(0.0, 1.0) } else { 0.0 })
}

/// An index list as `u32`s (negative entries read as out of range).
fn indices(p: &Property) -> Option<Vec<u32>> {
    let wide = |v: i64| u32::try_from(v).unwrap_or(u32::MAX);
    Some(match p {
        Property::ListChar(v) => v.iter().map(|&i| wide(i64::from(i))).collect(),
        Property::ListUChar(v) => v.iter().map(|&i| u32::from(i)).collect(),
        Property::ListShort(v) => v.iter().map(|&i| wide(i64::from(i))).collect(),
        Property::ListUShort(v) => v.iter().map(|&i| u32::from(i)).collect(),
        Property::ListInt(v) => v.iter().map(|&i| wide(i64::from(i))).collect(),
        Property::ListUInt(v) => v.clone(),
        _ => return None,
    })
}

/// One vertex: its position and, if the file has them, its colour.
fn vertex(e: &DefaultElement, what: &str, n: usize) -> Result<([f32; 3], Option<[f32; 3]>)> {
    let coord = |k: &str| e.get(k).and_then(scalar);
    let (Some(x), Some(y), Some(z)) = (coord("x"), coord("y"), coord("z")) else {
        return Err(Error::Input(format!("{what}: vertex {n} has no numeric x, y and z")));
    };
    let p = [x as f32, y as f32, z as f32];
    if !p.iter().all(|c| c.is_finite()) {
        return Err(Error::Input(format!("{what}: vertex {n}: coordinates {p:?} are not finite")));
    }
    let c = |k: &str| e.get(k).and_then(channel);
    let colour = match (c("red"), c("green"), c("blue")) {
        (Some(r), Some(g), Some(b)) => Some([r, g, b]),
        _ => None,
    };
    Ok((p, colour))
}

/// Reads a PLY file: one triangle fan per face, vertex colours interpolated where present.
pub(super) fn load(path: &Path) -> Result<(Mesh, Vec<Note>)> {
    let what = format!("mesh {}", path.display());
    let bytes = read_input(path, limits::MESH_BYTES, "mesh")?;
    let ply = Parser::<DefaultElement>::new()
        .read_ply(&mut bytes.as_slice())
        .map_err(|e| Error::Input(format!("{what}: not a readable PLY file ({e})")))?;
    let empty = Vec::new();
    let vertices = ply.payload.get("vertex").unwrap_or(&empty);
    let faces = ply.payload.get("face").unwrap_or(&empty);
    let mut points = Vec::with_capacity(vertices.len());
    let mut colours = Vec::with_capacity(vertices.len());
    for (n, v) in vertices.iter().enumerate() {
        let (p, c) = vertex(v, &what, n)?;
        points.push(p);
        colours.push(c);
    }
    let coloured = colours.iter().all(Option::is_some) && !colours.is_empty();
    let mut mesh = Mesh::default();
    let mut dropped = 0usize;
    for (n, face) in faces.iter().enumerate() {
        let list = face.get("vertex_indices").or_else(|| face.get("vertex_index"));
        let Some(ids) = list.and_then(indices) else {
            return Err(Error::Input(format!("{what}: face {n} has no vertex_indices list")));
        };
        let Some((&first, rest)) = ids.split_first() else { continue };
        for pair in rest.windows(2) {
            let tri = [first, pair[0], pair[1]];
            let at = |k: usize| tri.get(k).and_then(|&i| points.get(i as usize)).copied();
            let (Some(a), Some(b), Some(c)) = (at(0), at(1), at(2)) else {
                return Err(Error::Input(format!("{what}: face {n} refers to a missing vertex")));
            };
            let (colour, shading) = if coloured {
                let c = tri
                    .map(|i| colours.get(i as usize).copied().flatten().unwrap_or(DEFAULT_COLOUR));
                let mean = core::array::from_fn(|k| (c[0][k] + c[1][k] + c[2][k]) / 3.0);
                (mean, Shading::VertexColours(c))
            } else {
                (DEFAULT_COLOUR, Shading::Constant)
            };
            if !mesh.push([a, b, c], colour, shading) {
                dropped += 1;
            }
        }
    }
    let mut notes = Vec::new();
    if dropped > 0 {
        notes.push(format!("{dropped} triangle(s) of zero area dropped"));
    }
    Ok((
        mesh,
        notes.into_iter().map(|message| Note { file: path.to_path_buf(), message }).collect(),
    ))
}
