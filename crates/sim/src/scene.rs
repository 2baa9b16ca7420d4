//! Scenes: the vertical section of the world swept by the laser as the device pivots.
//!
//! A scene is a polyline of surfaces in the pivot plane: `x` is the horizontal distance forward
//! (metres), `y` the height above the reference floor (metres). Segments run forward (`x` never
//! decreases; vertical risers and drops are allowed, overhangs are not), so the polyline is the
//! ground profile and everything above it is free space.
//!
//! # TOML format
//! ```toml
//! name = "curb-up"                      # required
//! description = "A 15 cm curb 2 m ahead" # optional
//! start = [-1.0, 0.0]                    # required: first point of the polyline, [x, y] metres
//!
//! [device]                               # optional: a suggested pivot for this scene
//! wrist_height_m = 1.0                   # height of the wrist axis above y = 0
//! wrist_x_m = 0.0                        # horizontal position of the wrist axis
//! pitch_start_deg = -70.0                # pivot from here ...
//! pitch_end_deg = -5.0                   # ... to here (positive is up)
//!
//! [[segment]]                            # one per surface, in order along the polyline
//! kind = "floor"     # floor|riser|tread|curb|dropoff|wall|ramp|obstacle
//! to = [2.0, 0.0]    # end point [x, y], metres; starts where the previous segment ended
//! reflectance = 0.3  # optional diffuse reflectance 0..=1 (default depends on kind)
//! specular = 0.0     # optional share 0..=1 of specular reflection (for the camera renderer)
//! material = "asphalt" # optional name, for people
//! ```

use crate::error::FreeSpaceError;
use std::fmt;

use serde::Deserialize;

/// What a surface is, for people and for the ground truth.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum SurfaceKind {
    /// Horizontal ground.
    Floor,
    /// Vertical face of a step.
    Riser,
    /// Horizontal top of a step.
    Tread,
    /// Vertical face or top of a curb.
    Curb,
    /// The vertical fall of a drop-off (faces away from the user).
    Dropoff,
    /// A wall.
    Wall,
    /// A sloped ramp.
    Ramp,
    /// A face of a box-shaped obstacle.
    Obstacle,
}

impl SurfaceKind {
    /// Lower-case name, as in the TOML format.
    pub fn name(self) -> &'static str {
        match self {
            SurfaceKind::Floor => "floor",
            SurfaceKind::Riser => "riser",
            SurfaceKind::Tread => "tread",
            SurfaceKind::Curb => "curb",
            SurfaceKind::Dropoff => "dropoff",
            SurfaceKind::Wall => "wall",
            SurfaceKind::Ramp => "ramp",
            SurfaceKind::Obstacle => "obstacle",
        }
    }

    fn default_reflectance(self) -> f64 {
        match self {
            SurfaceKind::Floor | SurfaceKind::Tread => 0.3,
            SurfaceKind::Riser | SurfaceKind::Curb | SurfaceKind::Dropoff => 0.35,
            SurfaceKind::Wall => 0.6,
            SurfaceKind::Ramp => 0.3,
            SurfaceKind::Obstacle => 0.5,
        }
    }
}

/// How a surface reflects the laser (used by the camera renderer).
#[derive(Clone, Debug, PartialEq)]
pub struct Material {
    /// Name for people (e.g. "asphalt").
    pub name: String,
    /// Diffuse reflectance, 0..=1.
    pub reflectance: f64,
    /// Share of specular reflection, 0..=1.
    pub specular: f64,
}

/// One straight surface of the section.
#[derive(Clone, Debug, PartialEq)]
pub struct Segment {
    /// What it is.
    pub kind: SurfaceKind,
    /// Start point `[x, y]`, metres.
    pub from: [f64; 2],
    /// End point `[x, y]`, metres.
    pub to: [f64; 2],
    /// Optical properties.
    pub material: Material,
}

impl Segment {
    /// Angle of the segment's direction from the +x axis, radians.
    pub fn direction_rad(&self) -> f64 {
        (self.to[1] - self.from[1]).atan2(self.to[0] - self.from[0])
    }
}

/// A suggested pivot for a scene (the CLI can override every field).
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DeviceHint {
    /// Height of the wrist axis, metres.
    #[serde(default = "DeviceHint::default_height")]
    pub wrist_height_m: f64,
    /// Horizontal position of the wrist axis, metres.
    #[serde(default)]
    pub wrist_x_m: f64,
    /// Pitch at the start of a pivot, degrees (positive up).
    #[serde(default = "DeviceHint::default_start")]
    pub pitch_start_deg: f64,
    /// Pitch at the end of an upward pivot, degrees.
    #[serde(default = "DeviceHint::default_end")]
    pub pitch_end_deg: f64,
}

impl DeviceHint {
    fn default_height() -> f64 {
        1.0
    }
    fn default_start() -> f64 {
        -70.0
    }
    fn default_end() -> f64 {
        -10.0
    }
}

impl Default for DeviceHint {
    fn default() -> Self {
        DeviceHint {
            wrist_height_m: Self::default_height(),
            wrist_x_m: 0.0,
            pitch_start_deg: Self::default_start(),
            pitch_end_deg: Self::default_end(),
        }
    }
}

/// A scene: a named ground profile.
#[derive(Clone, Debug, PartialEq)]
pub struct Scene {
    /// Short name.
    pub name: String,
    /// One line for people.
    pub description: String,
    /// The surfaces, in order along the polyline.
    pub segments: Vec<Segment>,
    /// The suggested pivot.
    pub device: DeviceHint,
}

/// A scene file that could not be loaded.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneError {
    /// Where the scene came from (a path or `builtin:NAME`).
    pub source_name: String,
    /// 1-based line of the problem, when known.
    pub line: Option<usize>,
    /// What is wrong.
    pub message: String,
}

impl fmt::Display for SceneError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.line {
            Some(line) => write!(f, "{}:{}: {}", self.source_name, line, self.message),
            None => write!(f, "{}: {}", self.source_name, self.message),
        }
    }
}

impl std::error::Error for SceneError {}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SceneFile {
    name: String,
    #[serde(default)]
    description: String,
    start: toml::Spanned<[f64; 2]>,
    #[serde(default)]
    device: Option<DeviceHint>,
    #[serde(default)]
    segment: Vec<toml::Spanned<SegmentFile>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SegmentFile {
    kind: SurfaceKind,
    to: [f64; 2],
    reflectance: Option<f64>,
    specular: Option<f64>,
    material: Option<String>,
}

fn line_of(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].bytes().filter(|&b| b == b'\n').count() + 1
}

impl Scene {
    /// Parse and check a scene from TOML text; `source_name` names it in errors.
    pub fn from_toml(text: &str, source_name: &str) -> Result<Scene, SceneError> {
        let err = |line: Option<usize>, message: String| SceneError {
            source_name: source_name.to_string(),
            line,
            message,
        };
        let file: SceneFile = toml::from_str(text).map_err(|e| {
            let line = e.span().map(|s| line_of(text, s.start));
            err(line, e.message().trim().to_string())
        })?;
        if file.segment.is_empty() {
            return Err(err(None, "a scene needs at least one [[segment]]".into()));
        }
        let start_line = line_of(text, file.start.span().start);
        let mut prev = *file.start.get_ref();
        if !prev.iter().all(|v| v.is_finite()) {
            return Err(err(Some(start_line), "start point must be finite".into()));
        }
        let mut segments = Vec::with_capacity(file.segment.len());
        for (i, spanned) in file.segment.iter().enumerate() {
            let line = Some(line_of(text, spanned.span().start));
            let s = spanned.get_ref();
            let what = format!("segment {} ({})", i + 1, s.kind.name());
            if !s.to.iter().all(|v| v.is_finite()) {
                return Err(err(line, format!("{what}: end point must be finite")));
            }
            let (dx, dy) = (s.to[0] - prev[0], s.to[1] - prev[1]);
            if dx < -1e-12 {
                return Err(err(
                    line,
                    format!(
                        "{what}: goes backwards in x (from x = {} to x = {}); the polyline must run \
                         forward (overhangs are not supported)",
                        prev[0], s.to[0]
                    ),
                ));
            }
            if (dx * dx + dy * dy).sqrt() < 1e-6 {
                return Err(err(line, format!("{what}: has zero length")));
            }
            let reflectance = s.reflectance.unwrap_or(s.kind.default_reflectance());
            let specular = s.specular.unwrap_or(0.0);
            for (name, v) in [("reflectance", reflectance), ("specular", specular)] {
                if !(0.0..=1.0).contains(&v) {
                    return Err(err(line, format!("{what}: {name} {v} is outside 0..=1")));
                }
            }
            segments.push(Segment {
                kind: s.kind,
                from: prev,
                to: s.to,
                material: Material {
                    name: s.material.clone().unwrap_or_else(|| s.kind.name().to_string()),
                    reflectance,
                    specular,
                },
            });
            prev = s.to;
        }
        let device = file.device.unwrap_or_default();
        for (name, v) in [
            ("device.wrist_height_m", device.wrist_height_m),
            ("device.wrist_x_m", device.wrist_x_m),
            ("device.pitch_start_deg", device.pitch_start_deg),
            ("device.pitch_end_deg", device.pitch_end_deg),
        ] {
            if !v.is_finite() {
                return Err(err(None, format!("{name} must be finite")));
            }
        }
        Ok(Scene { name: file.name, description: file.description, segments, device })
    }

    /// Load a scene file.
    pub fn from_file(path: &std::path::Path) -> Result<Scene, SceneError> {
        let name = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| SceneError {
            source_name: name.clone(),
            line: None,
            message: format!("cannot read: {e}"),
        })?;
        Scene::from_toml(&text, &name)
    }

    /// Move the start of the scene's first segment `by_m` further back (for a walker who starts
    /// far from the scene's standing spot): a level first floor simply gets longer.
    pub fn extend_start_m(&mut self, by_m: f64) {
        if let Some(first) = self.segments.first_mut() {
            let dir = [first.from[0] - first.to[0], first.from[1] - first.to[1]];
            let len = dir[0].hypot(dir[1]);
            if len > 0.0 && by_m > 0.0 {
                first.from = [first.from[0] + dir[0] / len * by_m, first.from[1] + dir[1] / len * by_m];
            }
        }
    }

    /// Height of the ground at `x`: the highest point of the polyline above `x` (a vertical
    /// segment counts at its top). `None` beyond the ends of the scene.
    pub fn ground_height_m(&self, x_m: f64) -> Option<f64> {
        let mut best: Option<f64> = None;
        for s in &self.segments {
            let (x0, x1) = (s.from[0], s.to[0]);
            if x_m < x0 - 1e-12 || x_m > x1 + 1e-12 {
                continue;
            }
            let y = if (x1 - x0).abs() < 1e-12 {
                s.from[1].max(s.to[1])
            } else {
                s.from[1] + (s.to[1] - s.from[1]) * (x_m - x0) / (x1 - x0)
            };
            best = Some(best.map_or(y, |b: f64| b.max(y)));
        }
        best
    }

    /// Check that a point is in free space above the ground: the sensor must not be inside the
    /// floor or beyond the scene's ends.
    pub fn check_free_space(&self, point: [f64; 2]) -> Result<(), FreeSpaceError> {
        let [x_m, y_m] = point;
        match self.ground_height_m(x_m) {
            None => Err(FreeSpaceError::Outside {
                x_m,
                y_m,
                from_m: self.segments[0].from[0],
                to_m: self.segments[self.segments.len() - 1].to[0],
            }),
            Some(g) if y_m <= g => Err(FreeSpaceError::InsideGround { x_m, y_m, ground_m: g }),
            Some(_) => Ok(()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = r#"
name = "t"
start = [-1.0, 0.0]
[[segment]]
kind = "floor"
to = [2.0, 0.0]
[[segment]]
kind = "riser"
to = [2.0, 0.15]
"#;

    #[test]
    fn parses_a_good_scene() {
        let s = Scene::from_toml(GOOD, "t.toml").unwrap();
        assert_eq!(s.segments.len(), 2);
        assert_eq!(s.segments[1].from, [2.0, 0.0]);
        assert_eq!(s.ground_height_m(2.0), Some(0.15));
        assert_eq!(s.ground_height_m(1.0), Some(0.0));
        assert!(s.check_free_space([0.0, 1.0]).is_ok());
        assert!(s.check_free_space([0.0, -0.1]).unwrap_err().to_string().contains("inside the ground"));
        assert!(s.check_free_space([5.0, 1.0]).unwrap_err().to_string().contains("outside the scene"));
    }

    #[test]
    fn errors_name_the_line() {
        let bad_kind = GOOD.replace("kind = \"riser\"", "kind = \"stair\"");
        let e = Scene::from_toml(&bad_kind, "t.toml").unwrap_err();
        assert_eq!(e.line, Some(8), "{e}");
        assert!(e.to_string().starts_with("t.toml:8:"), "{e}");

        let backwards = GOOD.replace("to = [2.0, 0.15]", "to = [1.0, 0.15]");
        let e = Scene::from_toml(&backwards, "t.toml").unwrap_err();
        assert_eq!(e.line, Some(7), "{e}");
        assert!(e.message.contains("backwards"), "{e}");

        let refl = GOOD.replace("to = [2.0, 0.0]", "to = [2.0, 0.0]\nreflectance = 1.5");
        let e = Scene::from_toml(&refl, "t.toml").unwrap_err();
        assert!(e.message.contains("reflectance 1.5"), "{e}");

        let syntax = GOOD.replace("to = [2.0, 0.0]", "to = [2.0, ");
        assert!(Scene::from_toml(&syntax, "t.toml").unwrap_err().line.is_some());

        let e = Scene::from_toml("name = \"x\"\nstart = [0.0, 0.0]\n", "t.toml").unwrap_err();
        assert!(e.message.contains("at least one"), "{e}");
    }
}
