//! Volumetric path tracing of non-exponential grids, with Mitsuba 3's conventions so that an
//! image can be checked against Mitsuba 3 and scenes moved between the two.
//!
//! A grid is a medium inside its box with an index-matched boundary (no surface): extinction
//! `sigma_t` per world unit from the grid, the grid's RGB albedo, an isotropic phase function,
//! and the non-exponential transmittance model (or Beer-Lambert) for both free flights and
//! shadow rays ([`medium`]). Light comes from a sun (Mitsuba's `directional`: the direction it
//! travels, the irradiance on a surface facing it) and a constant environment ([`lights`]). The
//! integrator ([`path`]) samples free flights by the model's own inversion, adds next-event
//! estimation to both lights, and counts path length as Mitsuba's `max_depth` does. The same
//! grid, camera and lights written as a Mitsuba 3 scene ([`mitsuba`]) render there.
//!
//! ```
//! use nonexp_grid::SparseGrid;
//! use nonexp_render::{lights::Lights, medium::GridMedium, path::{render, Settings}};
//! use nonexp_simd::camera::Camera;
//! // A white furnace: a grid of albedo 1 in a constant environment of radiance 0.5 looks
//! // like the environment, whatever its extinction.
//! let grid = SparseGrid::from_dense(4, &[3.0; 64], None).unwrap();
//! let medium = GridMedium::new(&grid).with_albedo([1.0; 3]);
//! let lights = Lights { sun: None, environment: [0.5; 3] };
//! let camera = Camera::framing([0.0; 3], 1.0);
//! let settings = Settings { width: 8, height: 8, spp: 64, ..Settings::default() };
//! let mean = render(&medium, &lights, &camera, &settings).image.mean();
//! assert!((mean[1] - 0.5).abs() < 0.02, "{mean:?}");
//! ```
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod face_class;
pub mod image;
pub mod lights;
pub mod medium;
pub mod mesh;
pub mod mitsuba;
pub mod path;
pub mod phase;
pub mod scene;
pub mod transmittance;
pub mod warp;
