//! Range identities for a planar patch swept by a rotating beam (paper section 3).
//!
//! A plane at perpendicular distance `rho` with normal angle `phi`, seen from a sensor that
//! rotates about its own optical centre, gives `1/D(theta) = cos(theta - phi) / rho`. Both Eq (8)
//! and Eq (9) follow from it; they break when the sensor sits away from the pivot.

/// Eq (8): next range on a plane from the last two, for a known constant angular step
/// `gamma_rad`. `None` when the beam would not meet the plane (denominator not positive).
pub fn predict_eq8(d_prev_m: f64, d_curr_m: f64, gamma_rad: f64) -> Option<f64> {
    let den = 2.0 * d_prev_m * libm::cos(gamma_rad) - d_curr_m;
    if den > 0.0 { Some(d_curr_m * d_prev_m / den) } else { None }
}

/// Eq (9): next range on a plane from the last three, for an unknown constant angular step
/// (`gamma` eliminated). `None` when the denominator is not positive.
pub fn predict_eq9(d_nm2_m: f64, d_nm1_m: f64, d_n_m: f64) -> Option<f64> {
    let den = d_nm1_m / d_nm2_m + d_nm1_m / d_n_m - d_n_m / d_nm1_m;
    if den > 0.0 { Some(d_n_m / den) } else { None }
}

/// Plane prediction for arbitrary known pointing angles: the plane through the points
/// `(theta_a, d_a)` and `(theta_b, d_b)` (polar coordinates about the rotation centre) met by the
/// beam at `theta_c`. Eq (8) is the special case of equal steps. `None` when the beam at
/// `theta_c` does not meet that plane in front of the sensor.
pub fn predict_known_angle(
    theta_a_rad: f64,
    d_a_m: f64,
    theta_b_rad: f64,
    d_b_m: f64,
    theta_c_rad: f64,
) -> Option<f64> {
    // 1/D = u cos(theta) + v sin(theta) with (u, v) = (cos phi, sin phi) / rho.
    let (sa, ca) = (libm::sin(theta_a_rad), libm::cos(theta_a_rad));
    let (sb, cb) = (libm::sin(theta_b_rad), libm::cos(theta_b_rad));
    let det = ca * sb - sa * cb; // sin(theta_b - theta_a)
    if det.abs() < 1e-12 {
        return None;
    }
    let (ia, ib) = (1.0 / d_a_m, 1.0 / d_b_m);
    let u = (ia * sb - ib * sa) / det;
    let v = (ca * ib - cb * ia) / det;
    let inv = u * libm::cos(theta_c_rad) + v * libm::sin(theta_c_rad);
    if inv > 0.0 { Some(1.0 / inv) } else { None }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plane_range(rho: f64, phi: f64, theta: f64) -> f64 {
        rho / libm::cos(theta - phi)
    }

    #[test]
    fn eq8_eq9_and_known_angle_agree_on_a_plane() {
        let (rho, phi) = (1.2, -1.3);
        let gamma = 0.6f64.to_radians();
        let th = [-0.8, -0.8 + gamma, -0.8 + 2.0 * gamma, -0.8 + 3.0 * gamma];
        let d: [f64; 4] = core::array::from_fn(|i| plane_range(rho, phi, th[i]));
        let p8 = predict_eq8(d[1], d[2], gamma).unwrap();
        let p9 = predict_eq9(d[0], d[1], d[2]).unwrap();
        let pk = predict_known_angle(th[1], d[1], th[2], d[2], th[3]).unwrap();
        for p in [p8, p9, pk] {
            assert!((p - d[3]).abs() < 1e-12 * d[3], "{p} vs {}", d[3]);
        }
    }

    #[test]
    fn known_angle_handles_unequal_steps() {
        let (rho, phi) = (0.9, -1.5);
        let th = [-0.9, -0.85, -0.7];
        let d: [f64; 3] = core::array::from_fn(|i| plane_range(rho, phi, th[i]));
        let p = predict_known_angle(th[0], d[0], th[1], d[1], th[2]).unwrap();
        assert!((p - d[2]).abs() < 1e-12);
        // Eq (8) with the mean step is wrong here: the rate is not constant.
        let p8 = predict_eq8(d[0], d[1], (th[2] - th[0]) / 2.0).unwrap();
        assert!((p8 - d[2]).abs() > 1e-3);
    }
}
