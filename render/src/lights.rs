//! The lights, as Mitsuba 3 defines them.

/// A directional light (Mitsuba's `directional`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sun {
    /// The direction the light travels (towards the scene), need not be unit length.
    pub direction: [f64; 3],
    /// Irradiance on a surface facing the sun, linear RGB.
    pub irradiance: [f32; 3],
}

/// Everything that emits.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lights {
    /// The sun, if any; without one the environment is the only light.
    pub sun: Option<Sun>,
    /// Radiance of a constant environment (Mitsuba's `constant`), linear RGB.
    pub environment: [f32; 3],
}

/// The default sun: from above, behind and to the right of the default camera.
pub const DEFAULT_SUN_DIRECTION: [f64; 3] = [-0.3, -1.0, 0.8];
/// The default sun's irradiance: a surface facing it reflects about `Kd` in radiance.
pub const DEFAULT_SUN_IRRADIANCE: [f32; 3] = [3.0; 3];
/// The default environment's radiance: shadows stay readable.
pub const DEFAULT_ENVIRONMENT: [f32; 3] = [0.3; 3];

impl Default for Lights {
    fn default() -> Self {
        Lights {
            sun: Some(Sun { direction: DEFAULT_SUN_DIRECTION, irradiance: DEFAULT_SUN_IRRADIANCE }),
            environment: DEFAULT_ENVIRONMENT,
        }
    }
}

impl Sun {
    /// The unit direction towards the sun (against the light's travel); `None` for a zero or
    /// non-finite direction.
    #[must_use]
    pub fn towards(&self) -> Option<[f64; 3]> {
        let d = self.direction;
        let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        (len > 0.0 && len.is_finite()).then(|| d.map(|c| -c / len))
    }
}
