//! The straight pieces of rays that every marcher takes.

/// A segment in world space from `start` to `end`. Its parameter is world distance from
/// `start`: the traversal's entry and exit values, free-flight distances and step lengths are
/// all in world units along it.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Segment {
    pub start: [f32; 3],
    pub end: [f32; 3],
}

impl Segment {
    #[must_use]
    pub const fn new(start: [f32; 3], end: [f32; 3]) -> Self {
        Segment { start, end }
    }

    /// `end - start`.
    #[must_use]
    pub fn delta(&self) -> [f32; 3] {
        [self.end[0] - self.start[0], self.end[1] - self.start[1], self.end[2] - self.start[2]]
    }

    /// World length.
    #[must_use]
    pub fn length(&self) -> f32 {
        let d = self.delta();
        (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
    }

    /// The unit direction, `None` for zero or non-finite length.
    #[must_use]
    pub fn direction(&self) -> Option<[f32; 3]> {
        let d = self.delta();
        let len = self.length();
        (len > 0.0 && len.is_finite()).then(|| d.map(|c| c / len))
    }

    /// Both endpoints finite.
    #[must_use]
    pub fn is_finite(&self) -> bool {
        self.start.iter().chain(&self.end).all(|c| c.is_finite())
    }

    /// `[x0, y0, z0, x1, y1, z1]`, the order of the CSV files and the OpenVDB peer.
    #[must_use]
    pub const fn to_array(&self) -> [f32; 6] {
        let (a, b) = (self.start, self.end);
        [a[0], a[1], a[2], b[0], b[1], b[2]]
    }
}

impl From<[f32; 6]> for Segment {
    fn from(c: [f32; 6]) -> Self {
        Segment { start: [c[0], c[1], c[2]], end: [c[3], c[4], c[5]] }
    }
}

impl From<Segment> for [f32; 6] {
    fn from(s: Segment) -> Self {
        s.to_array()
    }
}
