//! Pinhole camera rays as segments, in the order packets want them.
//!
//! The default camera and the ray formula are the OpenVDB peer's (`make_case.py`, the
//! 400 x 250 camera), in `f64` rounded once to `f32`, so the segments match the peer's data.

use glam::DVec3;

use crate::segment::Segment;

/// The fraction of the image height (and width) left free on each side by [`Camera::showing`].
pub const MARGIN: f64 = 0.04;

/// A pinhole camera: segments from the eye through pixel centres.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// Where every segment starts (world units).
    pub eye: [f64; 3],
    /// The point the image's centre looks at (world units): with `eye` it gives the viewing
    /// direction, its distance does not matter. Equal to `eye` it is
    /// [`CameraError::EyeAtTarget`].
    pub target: [f64; 3],
    /// Which way is up in the image. Only its part across the viewing direction counts, so it
    /// need not be perpendicular to it nor of unit length; zero or parallel to the viewing
    /// direction it is [`CameraError::Up`].
    pub up: [f64; 3],
    /// Vertical field of view, degrees.
    pub vfov_degrees: f64,
    /// Segment length (world units).
    pub length: f64,
}

impl Default for Camera {
    /// The peer's camera: eye (1.75, 1.3, -0.95) looking at the cube's centre, 24 degrees
    /// vertical field of view, segments of length 4.
    fn default() -> Self {
        Camera {
            eye: [1.75, 1.3, -0.95],
            target: [0.5, 0.5, 0.5],
            up: [0.0, 1.0, 0.0],
            vfov_degrees: 24.0,
            length: 4.0,
        }
    }
}

/// A camera's frame for one image size: where each image position looks.
#[derive(Clone, Copy, Debug)]
pub struct View {
    eye: DVec3,
    fwd: DVec3,
    right: DVec3,
    up: DVec3,
    tan_half: f64,
    width: f64,
    height: f64,
}

impl View {
    /// The eye.
    #[must_use]
    pub fn eye(&self) -> [f64; 3] {
        self.eye.to_array()
    }

    /// The unit direction through image position `(x, y)`, in pixels from the top-left corner
    /// of the image (pixel `(col, row)` covers `[col, col + 1) x [row, row + 1)`, its centre is
    /// at `+ 0.5`). Square pixels; the vertical field of view spans the image's height.
    #[must_use]
    pub fn direction_at(&self, x: f64, y: f64) -> [f64; 3] {
        self.direction(x, y).to_array()
    }

    fn direction(&self, x: f64, y: f64) -> DVec3 {
        let (w, h, th) = (self.width, self.height, self.tan_half);
        let py = (1.0 - y / h * 2.0) * th;
        let px = (x / w * 2.0 - 1.0) * th * w / h;
        unit(self.fwd + px * self.right + py * self.up)
    }
}

/// `a / |a|` by division (a reciprocal would round the peer's rays differently).
fn unit(a: DVec3) -> DVec3 {
    a / a.length()
}

/// Why a camera cannot make rays.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum CameraError {
    /// The vertical field of view (degrees) is not in `(0, 180)`.
    FieldOfView(f64),
    /// The segment length is not positive and finite.
    Length(f64),
    /// The eye and the target are the same point.
    EyeAtTarget,
    /// `up` is zero or parallel to the viewing direction.
    Up,
}

impl core::fmt::Display for CameraError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            CameraError::FieldOfView(v) => {
                write!(f, "field of view {v}: must be in (0, 180) degrees")
            }
            CameraError::Length(l) => write!(f, "segment length {l}: must be positive and finite"),
            CameraError::EyeAtTarget => f.write_str("the eye and the target are the same point"),
            CameraError::Up => {
                f.write_str("the up direction is zero or parallel to the viewing direction")
            }
        }
    }
}

impl std::error::Error for CameraError {}

/// The camera settings a user may leave open: [`CameraFlags::resolve`] fills them in from the
/// box to show, as `nonexp render` and `nonexp render-transmittance` both do.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CameraFlags {
    /// [`Camera::eye`]; `None` stands back from the box just far enough to show all of it,
    /// moved along with a given target.
    pub eye: Option<[f64; 3]>,
    /// [`Camera::target`]; `None` is the box's centre.
    pub target: Option<[f64; 3]>,
    /// [`Camera::up`]; `None` is the default camera's `(0, 1, 0)`.
    pub up: Option<[f64; 3]>,
    /// Vertical field of view, degrees; `None` is the default camera's 24.
    pub vfov_degrees: Option<f64>,
    /// Segment length (world units); `None` reaches past the whole box from the eye.
    pub length: Option<f64>,
}

impl CameraFlags {
    /// The camera of the flags, the rest taken from [`Camera::showing`] the box `[lo, hi]` in a
    /// `width x height` image. A target given without an eye moves the eye with it, so the
    /// view keeps its direction and distance; the default length reaches past the whole box
    /// from wherever the eye is.
    ///
    /// What the flags leave open is rounded to [`PRINTED_DIGITS`] significant digits, so that
    /// the camera [`Camera::flags`] prints is the camera that was used: passed back, it gives
    /// the same image.
    ///
    /// # Errors
    /// The first problem of the resulting camera, as [`Camera::validate`] finds it.
    pub fn resolve(
        &self,
        lo: [f64; 3],
        hi: [f64; 3],
        width: u32,
        height: u32,
    ) -> Result<Camera, CameraError> {
        let shown = Camera::showing(lo, hi, width, height);
        let round = |v: [f64; 3]| v.map(rounded);
        let target = self.target.unwrap_or_else(|| round(shown.target));
        let eye = self.eye.unwrap_or_else(|| {
            round(core::array::from_fn(|a| shown.eye[a] + target[a] - shown.target[a]))
        });
        // From wherever the eye is, a segment of this length reaches past every point of the
        // box (no point of it is further than the centre plus half the diagonal); rounded up.
        let length = self.length.unwrap_or_else(|| {
            let (lo_v, hi_v) = (DVec3::from_array(lo), DVec3::from_array(hi));
            let reach = (DVec3::from_array(eye) - 0.5 * (lo_v + hi_v)).length();
            rounded((reach + (hi_v - lo_v).length()) * (1.0 + 1e-6))
        });
        let camera = Camera {
            eye,
            target,
            up: self.up.unwrap_or(shown.up),
            vfov_degrees: self.vfov_degrees.unwrap_or(shown.vfov_degrees),
            length,
        };
        camera.validate().map(|()| camera)
    }

    /// Whether the flags leave the view to the scene: without both an eye and a target,
    /// [`resolve`](Self::resolve) stands the camera where the box it is given decides, so the
    /// image depends on which box that is (and a command says so). An up, a field of view or a
    /// length left out does not count: the first two default to the default camera's, and the
    /// default length only reaches past the box, it does not change what the image shows.
    #[must_use]
    pub fn leaves_view_open(&self) -> bool {
        self.eye.is_none() || self.target.is_none()
    }
}

/// Significant digits of the camera values [`CameraFlags::resolve`] makes and
/// [`Camera::flags`] prints.
pub const PRINTED_DIGITS: usize = 7;

/// `v` to [`PRINTED_DIGITS`] significant digits (the nearest `f64` to that decimal).
fn rounded(v: f64) -> f64 {
    format!("{v:.*e}", PRINTED_DIGITS - 1).parse().unwrap_or(v)
}

/// A number as a user would type it: plain decimals for everyday magnitudes, scientific
/// notation for the rest, and in both the fewest digits that read back as `v`.
fn typed(v: f64) -> String {
    if v == 0.0 || (1e-4..1e15).contains(&v.abs()) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

impl Camera {
    /// The camera as the command-line flags that give it back: `--eye X,Y,Z --target X,Y,Z
    /// --up X,Y,Z --fov DEG`, then `--length L` when `with_length`.
    #[must_use]
    pub fn flags(&self, with_length: bool) -> String {
        let v = |v: [f64; 3]| v.map(typed).join(",");
        let mut out = format!(
            "--eye {} --target {} --up {} --fov {}",
            v(self.eye),
            v(self.target),
            v(self.up),
            typed(self.vfov_degrees)
        );
        if with_length {
            out.push_str(&format!(" --length {}", typed(self.length)));
        }
        out
    }

    /// The default view moved and scaled onto the cube `origin + [0, edge]^3`: the eye at
    /// `origin + (1.75, 1.3, -0.95) edge`, looking at the centre, segments long enough to leave
    /// the cube ([`reach`](Self::reach)).
    #[must_use]
    pub fn framing(origin: [f64; 3], edge: f64) -> Camera {
        let d = Camera::default();
        let mut camera = Camera {
            eye: core::array::from_fn(|a| origin[a] + d.eye[a] * edge),
            target: core::array::from_fn(|a| origin[a] + 0.5 * edge),
            ..d
        };
        camera.length = camera.reach(edge);
        camera
    }

    /// The default view's direction and field of view, moved back just far enough that the
    /// whole box `[lo, hi]` is in a `width x height` image, with a margin of [`MARGIN`] of the
    /// image on every side: what a user sees first of a scene should be all of it.
    ///
    /// Each corner `c` (relative to the box's centre, in the camera's frame: `x` right, `y` up,
    /// `z` forward) is inside the frustum of an eye at distance `D` when `|x| <= tx (D + z)` and
    /// `|y| <= ty (D + z)`, `tx`, `ty` the tangents of the half angles; `D` is the least that
    /// holds for all eight.
    #[must_use]
    pub fn showing(lo: [f64; 3], hi: [f64; 3], width: u32, height: u32) -> Camera {
        let d = Camera::default();
        let (lo_v, hi_v) = (DVec3::from_array(lo), DVec3::from_array(hi));
        let centre = 0.5 * (lo_v + hi_v);
        let fwd = unit(DVec3::from_array(d.target) - DVec3::from_array(d.eye));
        let right = unit(fwd.cross(DVec3::from_array(d.up)));
        let up = right.cross(fwd);
        let ty = (d.vfov_degrees.to_radians() / 2.0).tan() * (1.0 - 2.0 * MARGIN);
        let tx = ty * f64::from(width.max(1)) / f64::from(height.max(1));
        let mut dist = 0.0f64;
        for corner in 0..8 {
            let pick = |a: usize| if corner >> a & 1 == 1 { hi_v[a] } else { lo_v[a] };
            let c = DVec3::new(pick(0), pick(1), pick(2)) - centre;
            let (x, y, z) = (c.dot(right), c.dot(up), c.dot(fwd));
            dist = dist.max(x.abs() / tx - z).max(y.abs() / ty - z);
        }
        let diagonal = (hi_v - lo_v).length();
        // A point box still needs an eye apart from the target.
        let dist = dist.max(1e-3 * diagonal).max(f64::MIN_POSITIVE.sqrt());
        let eye = centre - dist * fwd;
        Camera {
            eye: eye.to_array(),
            target: centre.to_array(),
            up: d.up,
            vfov_degrees: d.vfov_degrees,
            length: dist + diagonal,
        }
    }

    /// A segment length for a cube of side `edge` around the target: 4 edges (the default
    /// camera's length, scaled), and never shorter than the distance to the target plus the
    /// cube's diagonal, so that every ray leaves the cube.
    #[must_use]
    pub fn reach(&self, edge: f64) -> f64 {
        let dist = (DVec3::from_array(self.target) - DVec3::from_array(self.eye)).length();
        (Camera::default().length * edge).max(dist + edge * 3f64.sqrt())
    }

    /// Checks that the camera can make rays.
    ///
    /// # Errors
    /// The first problem found, as a [`CameraError`].
    pub fn validate(&self) -> Result<(), CameraError> {
        if !(self.vfov_degrees > 0.0 && self.vfov_degrees < 180.0) {
            return Err(CameraError::FieldOfView(self.vfov_degrees));
        }
        if !(self.length > 0.0 && self.length.is_finite()) {
            return Err(CameraError::Length(self.length));
        }
        let fwd = DVec3::from_array(self.target) - DVec3::from_array(self.eye);
        if fwd.length().is_nan() || fwd.length() <= 0.0 {
            return Err(CameraError::EyeAtTarget);
        }
        let up = DVec3::from_array(self.up);
        let side = unit(fwd).cross(up);
        if !(up.length() > 0.0 && side.length() > 1e-9 * up.length()) {
            return Err(CameraError::Up);
        }
        Ok(())
    }

    /// The camera's frame for a `width x height` image, computed once per image.
    #[must_use]
    pub fn view(&self, width: u32, height: u32) -> View {
        let eye = DVec3::from_array(self.eye);
        let fwd = unit(DVec3::from_array(self.target) - eye);
        let right = unit(fwd.cross(DVec3::from_array(self.up)));
        View {
            eye,
            fwd,
            right,
            up: right.cross(fwd),
            tan_half: (self.vfov_degrees.to_radians() / 2.0).tan(),
            width: f64::from(width),
            height: f64::from(height),
        }
    }

    /// The segments of image row `row` (of `height`, top row 0), left to right, appended to
    /// `out`: a band of rows needs no full-image segment array.
    pub fn row_segments(&self, width: u32, height: u32, row: u32, out: &mut Vec<Segment>) {
        let view = self.view(width, height);
        for col in 0..width {
            let d = view.direction(f64::from(col) + 0.5, f64::from(row) + 0.5);
            let end = view.eye + self.length * d;
            out.push(Segment::new(view.eye.as_vec3().to_array(), end.as_vec3().to_array()));
        }
    }

    /// `width x height` camera segments, row-major from the top-left pixel (so consecutive
    /// segments, and the packets of eight made from them, are neighbouring pixels of one row).
    #[must_use]
    pub fn segments(&self, width: u32, height: u32) -> Vec<Segment> {
        let mut out = Vec::with_capacity(width as usize * height as usize);
        for row in 0..height {
            self.row_segments(width, height, row, &mut out);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    fn direction(s: &Segment) -> DVec3 {
        let d = DVec3::from_array(s.end.map(f64::from)) - DVec3::from_array(s.start.map(f64::from));
        d / d.length()
    }

    /// The middle pixel of an odd image looks at the target, and the top and bottom rows' pixel
    /// centres are `(1 - 1/h) tan(fov/2)` from the axis: the pinhole model, from its definition.
    #[test]
    fn rays_follow_the_pinhole_model() {
        let camera = Camera {
            eye: [0.2, -0.4, 3.0],
            target: [0.1, 0.3, -0.5],
            up: [0.0, 1.0, 0.0],
            vfov_degrees: 40.0,
            length: 2.5,
        };
        let (w, h) = (31u32, 21u32);
        let segs = camera.segments(w, h);
        assert_eq!(segs.len(), (w * h) as usize);
        let axis = (DVec3::from_array(camera.target) - DVec3::from_array(camera.eye)).normalize();
        let middle = &segs[(h / 2 * w + w / 2) as usize];
        assert!(direction(middle).dot(axis) > 1.0 - 1e-12);
        assert!((f64::from(middle.length()) - camera.length).abs() < 1e-6);
        let half = (camera.vfov_degrees.to_radians() / 2.0).tan() * (1.0 - 1.0 / f64::from(h));
        for (row, sign) in [(0u32, 1.0), (h - 1, -1.0)] {
            let d = direction(&segs[(row * w + w / 2) as usize]);
            let off_axis = d - axis * d.dot(axis);
            let tangent = off_axis.length() / d.dot(axis);
            assert!((tangent - half).abs() < 1e-6, "row {row}: {tangent} vs {half}");
            assert_eq!(off_axis.y.signum(), sign, "row {row} is on the wrong side");
        }
        // Rows run left to right: the first pixel of a row is left of the last.
        let right = axis.cross(DVec3::Y);
        assert!(
            direction(&segs[0]).dot(right) < 0.0
                && direction(&segs[(w - 1) as usize]).dot(right) > 0.0
        );
    }

    #[test]
    fn framing_the_unit_cube_is_the_default_view_and_bad_cameras_are_named() {
        assert_eq!(Camera::framing([0.0; 3], 1.0), Camera::default());
        let moved = Camera::framing([1.0, 2.0, 3.0], 2.0);
        assert_eq!(moved.target, [2.0, 3.0, 4.0]);
        assert!(
            moved.length
                >= (DVec3::from_array(moved.target) - DVec3::from_array(moved.eye)).length()
                    + 2.0 * 3f64.sqrt()
        );
        let d = Camera::default();
        assert_eq!(d.validate(), Ok(()));
        assert_eq!(
            Camera { vfov_degrees: 180.0, ..d }.validate(),
            Err(CameraError::FieldOfView(180.0))
        );
        assert_eq!(
            Camera { length: f64::INFINITY, ..d }.validate(),
            Err(CameraError::Length(f64::INFINITY))
        );
        assert_eq!(Camera { target: d.eye, ..d }.validate(), Err(CameraError::EyeAtTarget));
        assert_eq!(Camera { up: [0.0; 3], ..d }.validate(), Err(CameraError::Up));
        let along = [d.target[0] - d.eye[0], d.target[1] - d.eye[1], d.target[2] - d.eye[2]];
        assert_eq!(Camera { up: along, ..d }.validate(), Err(CameraError::Up));
    }

    #[test]
    fn resolved_cameras_print_as_flags_that_give_them_back() {
        let parse = |t: &str| -> [f64; 3] {
            let v: Vec<f64> = t.split(',').map(|c| c.parse().unwrap()).collect();
            [v[0], v[1], v[2]]
        };
        for (lo, hi) in [
            ([0.0, 0.0, 0.0], [1.0, 1.0, 1.0]),
            ([-3.1, 0.2, 1.0], [5.0, 0.5, 2.7]),
            ([1e20, 0.0, 0.0], [3e20, 1e20, 1e20]),
            ([1e-9, 0.0, 0.0], [3e-9, 1e-9, 1e-9]),
        ] {
            let camera = CameraFlags::default().resolve(lo, hi, 320, 240).unwrap();
            let text = camera.flags(true);
            let words: Vec<&str> = text.split(' ').collect();
            assert_eq!(words.len(), 10, "{text}");
            let back = Camera {
                eye: parse(words[1]),
                target: parse(words[3]),
                up: parse(words[5]),
                vfov_degrees: words[7].parse().unwrap(),
                length: words[9].parse().unwrap(),
            };
            assert_eq!(back, camera, "{text}");
            // Seven significant digits at most, and no long decimals.
            assert!(words.iter().all(|w| w.len() <= 48), "{text}");
            for number in words.iter().skip(1).step_by(2).flat_map(|w| w.split(',')) {
                let mantissa = number.split('e').next().unwrap();
                let digits = mantissa.chars().filter(char::is_ascii_digit).count();
                let leading = mantissa.trim_start_matches(['-', '0', '.']).len();
                assert!(leading <= PRINTED_DIGITS + 1 && digits <= 12, "{number} in {text}");
            }
            // Within a rounding of the framing camera.
            let shown = Camera::showing(lo, hi, 320, 240);
            for a in 0..3 {
                let tol = 1e-6 * shown.length;
                assert!((camera.eye[a] - shown.eye[a]).abs() <= tol, "{text}");
                assert!((camera.target[a] - shown.target[a]).abs() <= tol, "{text}");
            }
            assert!(camera.length >= shown.length, "{text}");
        }
        // A target alone moves the eye with it; given values are kept as they are.
        let lo_hi = ([0.0; 3], [1.0; 3]);
        let plain = CameraFlags::default().resolve(lo_hi.0, lo_hi.1, 100, 100).unwrap();
        let flags = CameraFlags { target: Some([1.5, 0.5, 0.5]), ..CameraFlags::default() };
        let moved = flags.resolve(lo_hi.0, lo_hi.1, 100, 100).unwrap();
        assert_eq!(moved.target, [1.5, 0.5, 0.5]);
        assert!((moved.eye[0] - plain.eye[0] - 1.0).abs() < 1e-6);
        let flags = CameraFlags { eye: Some([0.1, 0.2, 0.3]), ..CameraFlags::default() };
        let given = flags.resolve(lo_hi.0, lo_hi.1, 100, 100).unwrap();
        assert_eq!(given.eye, [0.1, 0.2, 0.3]);
        // A far eye gets segments that still reach the box.
        let far = CameraFlags { eye: Some([12.0, -1.0, -30.0]), ..CameraFlags::default() };
        let far = far.resolve(lo_hi.0, lo_hi.1, 100, 100).unwrap();
        for corner in 0..8 {
            let c = DVec3::new(
                f64::from(corner & 1),
                f64::from(corner >> 1 & 1),
                f64::from(corner >> 2),
            );
            let d = (c - DVec3::from_array(far.eye)).length();
            assert!(far.length >= d, "corner {corner}: {d} beyond {}", far.length);
        }
        let flags = CameraFlags { eye: Some([0.5; 3]), ..CameraFlags::default() };
        assert_eq!(flags.resolve(lo_hi.0, lo_hi.1, 100, 100), Err(CameraError::EyeAtTarget));
    }

    /// The view is left to the scene unless both the eye and the target are given; the other
    /// flags do not count.
    #[test]
    fn only_eye_and_target_close_the_view() {
        let (eye, target) = (Some([3.0, 2.0, 1.0]), Some([0.5; 3]));
        let open = CameraFlags::default();
        assert!(open.leaves_view_open());
        assert!(CameraFlags { eye, ..open }.leaves_view_open());
        assert!(CameraFlags { target, ..open }.leaves_view_open());
        let rest = CameraFlags {
            up: Some([0.0, 0.0, 1.0]),
            vfov_degrees: Some(30.0),
            length: Some(2.0),
            ..open
        };
        assert!(rest.leaves_view_open());
        assert!(!CameraFlags { eye, target, ..open }.leaves_view_open());
        assert!(!CameraFlags { eye, target, ..rest }.leaves_view_open());
    }

    /// Every corner of the box projects inside the image, within the margin, and one of them
    /// touches the margin: the pinhole projection of the corners, from its definition.
    #[test]
    fn showing_fits_the_box_tightly() {
        for (lo, hi, w, h) in [
            ([0.0, 0.0, 0.0], [1.0, 1.0, 1.0], 200u32, 200u32),
            ([-3.0, 0.0, 1.0], [5.0, 0.5, 2.0], 400, 250),
            ([0.0, -10.0, 0.0], [0.1, 10.0, 0.1], 100, 300),
        ] {
            let camera = Camera::showing(lo, hi, w, h);
            assert_eq!(camera.validate(), Ok(()));
            let view = camera.view(w, h);
            let th = (camera.vfov_degrees.to_radians() / 2.0).tan();
            let mut widest = 0.0f64;
            for corner in 0..8 {
                let pick = |a: usize| if corner >> a & 1 == 1 { hi[a] } else { lo[a] };
                let p = DVec3::new(pick(0), pick(1), pick(2)) - view.eye;
                let z = p.dot(view.fwd);
                assert!(z > 0.0);
                // Normalised image coordinates in [-1, 1] over the whole image.
                let u = p.dot(view.right) / z / (th * f64::from(w) / f64::from(h));
                let v = p.dot(view.up) / z / th;
                let limit = 1.0 - 2.0 * MARGIN;
                assert!(u.abs() <= limit + 1e-9 && v.abs() <= limit + 1e-9, "{u} {v}");
                widest = widest.max(u.abs()).max(v.abs());
                assert!(camera.length >= p.length(), "the rays end before the corner");
            }
            assert!(widest > 1.0 - 2.0 * MARGIN - 1e-9, "not tight: {widest}");
        }
    }
}
