//! Ray casting in a scene's section: where the laser beam meets the ground.

use crate::scene::Scene;

/// Where a ray met the scene.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// Distance along the ray, metres.
    pub range_m: f64,
    /// Index of the segment hit.
    pub segment: usize,
    /// Hit point `[x, y]`, metres.
    pub point: [f64; 2],
    /// Angle between the ray and the surface normal, radians (0 = head-on, pi/2 = grazing).
    pub incidence_rad: f64,
}

/// The first surface met by the ray from `origin` along the unit direction `(cos a, sin a)` for
/// `angle_rad = a`; `None` if the ray leaves the scene without meeting anything.
pub fn cast(scene: &Scene, origin: [f64; 2], angle_rad: f64) -> Option<Hit> {
    let u = [angle_rad.cos(), angle_rad.sin()];
    let mut best: Option<Hit> = None;
    for (i, s) in scene.segments.iter().enumerate() {
        let e = [s.to[0] - s.from[0], s.to[1] - s.from[1]];
        // origin + t u = from + k e  =>  t u - k e = from - origin
        let den = u[0] * (-e[1]) - u[1] * (-e[0]);
        if den.abs() < 1e-15 {
            continue; // parallel
        }
        let w = [s.from[0] - origin[0], s.from[1] - origin[1]];
        let t = (w[0] * (-e[1]) - w[1] * (-e[0])) / den;
        let k = (u[0] * w[1] - u[1] * w[0]) / den;
        if t <= 1e-9 || !(-1e-12..=1.0 + 1e-12).contains(&k) {
            continue;
        }
        if best.is_some_and(|b| b.range_m <= t) {
            continue;
        }
        let len = (e[0] * e[0] + e[1] * e[1]).sqrt();
        let cos_inc = ((u[0] * e[1] - u[1] * e[0]) / len).abs();
        best = Some(Hit {
            range_m: t,
            segment: i,
            point: [origin[0] + t * u[0], origin[1] + t * u[1]],
            incidence_rad: cos_inc.clamp(0.0, 1.0).acos(),
        });
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::library;

    #[test]
    fn wall_range_is_distance_over_cos() {
        let scene = library::builtin("wall").unwrap();
        let wall_x = scene.segments.iter().find(|s| s.kind.name() == "wall").unwrap().from[0];
        let origin = [0.0, 1.0];
        for deg in [-20.0f64, -10.0, 0.0, 10.0, 25.0] {
            let a = deg.to_radians();
            let h = cast(&scene, origin, a).unwrap();
            assert!((h.range_m - wall_x / a.cos()).abs() < 1e-12, "{deg}: {h:?}");
            assert!((h.incidence_rad - a.abs()).abs() < 1e-9);
        }
    }

    #[test]
    fn nearest_surface_wins_and_sky_is_none() {
        let scene = library::builtin("obstacle").unwrap();
        assert!(cast(&scene, [0.0, 1.0], 80f64.to_radians()).is_none());
        let h = cast(&scene, [0.0, 1.0], -90f64.to_radians()).unwrap();
        assert!((h.range_m - 1.0).abs() < 1e-12);
    }
}
