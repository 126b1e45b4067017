//! The lights, as Mitsuba 3 defines them, and the defaults `nonexp render` and `nonexp export`
//! share.

/// The default sun's direction of travel: from above, a little from +x and -z.
pub const DEFAULT_SUN_DIRECTION: [f64; 3] = [-0.5, -1.0, 0.4];
/// The default sun's irradiance, linear RGB.
pub const DEFAULT_SUN_IRRADIANCE: [f32; 3] = [3.0; 3];
/// The default environment's radiance, linear RGB.
pub const DEFAULT_ENVIRONMENT: [f32; 3] = [0.3; 3];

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
    pub sun: Option<Sun>,
    /// Radiance of a constant environment (Mitsuba's `constant`), linear RGB.
    pub environment: [f32; 3],
}

impl Default for Sun {
    /// [`DEFAULT_SUN_DIRECTION`] with [`DEFAULT_SUN_IRRADIANCE`].
    fn default() -> Self {
        Sun { direction: DEFAULT_SUN_DIRECTION, irradiance: DEFAULT_SUN_IRRADIANCE }
    }
}

impl Default for Lights {
    /// The default sun in the default environment.
    fn default() -> Self {
        Lights { sun: Some(Sun::default()), environment: DEFAULT_ENVIRONMENT }
    }
}

/// Why lights cannot be made from the given numbers.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LightsError {
    /// The sun's direction is zero or not finite.
    SunDirection([f64; 3]),
    /// The sun's irradiance has a negative or non-finite channel.
    SunIrradiance([f64; 3]),
    /// The environment's radiance has a negative or non-finite channel.
    Environment([f64; 3]),
}

impl core::fmt::Display for LightsError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            LightsError::SunDirection(d) => write!(f, "sun direction {d:?}: must be non-zero"),
            LightsError::SunIrradiance(v) => {
                write!(f, "sun irradiance {v:?}: must be finite and non-negative")
            }
            LightsError::Environment(v) => {
                write!(f, "environment radiance {v:?}: must be finite and non-negative")
            }
        }
    }
}

impl std::error::Error for LightsError {}

impl Lights {
    /// A sun travelling along `sun_direction` with `sun_irradiance` (none if that is zero) and
    /// an environment of radiance `environment`, checked.
    ///
    /// # Errors
    /// The first value that is out of range.
    pub fn new(
        sun_direction: [f64; 3],
        sun_irradiance: [f64; 3],
        environment: [f64; 3],
    ) -> Result<Lights, LightsError> {
        let colour = |v: [f64; 3]| v.iter().all(|c| c.is_finite() && *c >= 0.0);
        if !colour(sun_irradiance) {
            return Err(LightsError::SunIrradiance(sun_irradiance));
        }
        if !colour(environment) {
            return Err(LightsError::Environment(environment));
        }
        let sun = Sun { direction: sun_direction, irradiance: sun_irradiance.map(|c| c as f32) };
        if sun.towards().is_none() {
            return Err(LightsError::SunDirection(sun_direction));
        }
        Ok(Lights {
            sun: (sun.irradiance != [0.0; 3]).then_some(sun),
            environment: environment.map(|c| c as f32),
        })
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
