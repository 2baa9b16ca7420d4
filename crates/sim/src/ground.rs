//! The ground a walker's feet follow: when the walk reaches a curb or a step, the body (and the
//! wrist with it) goes up or down by its height, over a stride, as a person's does.
//!
//! The scene's section is a polyline; its height under the feet is a sum of steps (vertical
//! segments) and changes of slope (the ends of ramps). The body does not follow that corner by
//! corner: each step is smoothed over [`STRIDE_M`] with a quintic smoothstep (continuous in
//! height, velocity and acceleration, so the simulated accelerometer reads a finite push, not a
//! jolt), and each change of slope with its integral.

use crate::SimError;
use crate::scene::Scene;

/// The length over which the body rises onto a step, metres: about one stride.
pub const STRIDE_M: f64 = 0.7;
/// The feet are this far behind the wrist, metres (the hand is held out ahead of the body).
pub const FEET_BEHIND_WRIST_M: f64 = 0.35;
/// A vertical face higher than this cannot be stepped onto, metres: a walk that reaches it has
/// walked into a wall.
pub const MAX_STEP_M: f64 = 0.3;

/// The walked ground: its height at the start, its steps and its changes of slope.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct WalkedGround {
    /// Height left of every corner, metres.
    base_m: f64,
    /// `(x_m, rise_m)`: a vertical face at `x_m`.
    steps: Vec<(f64, f64)>,
    /// `(x_m, slope_change)`: the ground's slope changes by this much at `x_m`.
    bends: Vec<(f64, f64)>,
}

/// The quintic smoothstep on `[0, 1]`, 0 before and 1 after.
fn smoothstep(u: f64) -> f64 {
    let u = u.clamp(0.0, 1.0);
    u * u * u * (10.0 + u * (-15.0 + 6.0 * u))
}

/// The integral of [`smoothstep`] from 0 to `u`.
fn smoothstep_integral(u: f64) -> f64 {
    if u <= 0.0 {
        0.0
    } else if u >= 1.0 {
        u - 0.5
    } else {
        u * u * u * u * (2.5 + u * (-3.0 + u))
    }
}

impl WalkedGround {
    /// The ground of a scene's section (which runs left to right; a segment that turns back is
    /// an overhang nobody walks on and is skipped).
    pub fn of_scene(scene: &Scene) -> WalkedGround {
        let mut g =
            WalkedGround { base_m: scene.segments.first().map_or(0.0, |s| s.from[1]), ..Default::default() };
        let mut slope = 0.0;
        for s in &scene.segments {
            let (dx, dy) = (s.to[0] - s.from[0], s.to[1] - s.from[1]);
            if dx.abs() < 1e-9 {
                g.steps.push((s.from[0], dy));
            } else if dx > 0.0 {
                let m = dy / dx;
                if m != slope {
                    g.bends.push((s.from[0], m - slope));
                    slope = m;
                }
            }
        }
        g
    }

    /// The height of the walker's body above its height at the start of the ground, at feet
    /// position `x_m`: the ground smoothed over a stride.
    pub fn body_height_m(&self, x_m: f64) -> f64 {
        let u = |x0: f64| (x_m - x0) / STRIDE_M + 0.5;
        let steps: f64 = self.steps.iter().map(|&(x0, rise)| rise * smoothstep(u(x0))).sum();
        let bends: f64 = self.bends.iter().map(|&(x0, dm)| dm * STRIDE_M * smoothstep_integral(u(x0))).sum();
        self.base_m + steps + bends
    }

    /// Check that a walk whose feet go from `from_m` to `to_m` steps onto nothing too high to
    /// step onto.
    pub fn check_walk(&self, from_m: f64, to_m: f64) -> Result<(), SimError> {
        let reach = 0.5 * STRIDE_M;
        match self
            .steps
            .iter()
            .find(|&&(x, rise)| rise.abs() > MAX_STEP_M && x > from_m - reach && x < to_m + reach)
        {
            Some(&(x, rise)) => Err(SimError::invalid(
                "walk",
                format!(
                    "the walk reaches a face {:.2} m high at x = {x:.2} m, more than a step ({MAX_STEP_M} m): stop the walk before it",
                    rise.abs()
                ),
            )),
            None => Ok(()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn curb_and_ramp() -> Scene {
        let text = r#"
name = "t"
start = [-2.0, 0.0]
[[segment]]
kind = "floor"
to = [1.0, 0.0]
[[segment]]
kind = "curb"
to = [1.0, 0.15]
[[segment]]
kind = "floor"
to = [3.0, 0.15]
[[segment]]
kind = "ramp"
to = [5.0, 0.35]
[[segment]]
kind = "floor"
to = [9.0, 0.35]
"#;
        Scene::from_toml(text, "test").unwrap()
    }

    #[test]
    fn the_body_rises_onto_a_curb_over_a_stride_and_follows_a_ramp() {
        let g = WalkedGround::of_scene(&curb_and_ramp());
        assert!(g.body_height_m(0.0).abs() < 1e-12);
        assert!(g.body_height_m(1.0 - 0.5 * STRIDE_M).abs() < 1e-12);
        assert!((g.body_height_m(1.0) - 0.075).abs() < 1e-12, "half-way up at the face");
        assert!((g.body_height_m(1.0 + 0.5 * STRIDE_M) - 0.15).abs() < 1e-12);
        assert!((g.body_height_m(2.5) - 0.15).abs() < 1e-12);
        // On the ramp, a stride past its foot: the ramp's own height.
        assert!((g.body_height_m(4.0) - 0.25).abs() < 1e-9, "{}", g.body_height_m(4.0));
        assert!((g.body_height_m(7.0) - 0.35).abs() < 1e-9);
        // Smooth: no second difference anywhere beyond what a stride allows.
        let h = 1e-3;
        let worst = (0..9000)
            .map(|i| -1.0 + i as f64 * 1e-3)
            .map(|x| (g.body_height_m(x - h) - 2.0 * g.body_height_m(x) + g.body_height_m(x + h)) / (h * h))
            .fold(0.0f64, |a, b| a.max(b.abs()));
        // The quintic's curvature peaks at 10 / sqrt(3) / L^2 times the rise.
        assert!(worst < 0.15 * 5.78 / (STRIDE_M * STRIDE_M) + 0.01, "{worst}");
    }

    #[test]
    fn a_walk_into_a_wall_is_refused() {
        let text = r#"
name = "w"
start = [-2.0, 0.0]
[[segment]]
kind = "floor"
to = [3.0, 0.0]
[[segment]]
kind = "wall"
to = [3.0, 2.0]
"#;
        let g = WalkedGround::of_scene(&Scene::from_toml(text, "test").unwrap());
        assert!(g.check_walk(-1.0, 2.0).is_ok());
        let e = g.check_walk(-1.0, 3.2).unwrap_err().to_string();
        assert!(e.contains("2.00 m high at x = 3.00"), "{e}");
    }
}
