//! Measurement noise: what a real sensor makes of the true range and pitch.
//!
//! For the triangulation camera, noise is added where it physically arises, on the position of
//! the return on the sensor: true range -> pixel offset (Eq 1 inverted) -> plus Gaussian
//! sub-pixel noise -> optional rounding to whole pixels -> range (Eq 1). Range noise therefore
//! grows with distance the way Eq (12) says. Spurious returns (a distractor detected instead of
//! the spot) land anywhere on the usable part of the sensor; dropouts report no return.

use crate::error::SimError;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use vcane_core::Sensor;

/// How the range reading is corrupted.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum RangeNoise {
    /// The true range, exactly.
    Exact,
    /// A triangulation camera: Gaussian noise of `sigma_px` pixels on the return's position,
    /// optionally rounded to whole pixels.
    Camera {
        /// The sensor geometry.
        sensor: Sensor,
        /// Standard deviation of the return's position, pixels.
        sigma_px: f64,
        /// Round the position to whole pixels (no sub-pixel interpolation).
        quantise: bool,
    },
    /// A time-of-flight lidar: Gaussian noise of `sigma_m + relative * range`.
    Lidar {
        /// Constant part of the standard deviation, metres.
        sigma_m: f64,
        /// Part proportional to range (0.005 = 0.5 %).
        relative: f64,
    },
}

/// How the pitch reading (a gyro integrated into an angle) is corrupted.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct PitchNoise {
    /// Constant rate bias of the gyro (the residual after a power-on calibration), integrated
    /// into a drift, radians per second.
    pub bias_rad_s: f64,
    /// White noise on each pitch reading, radians.
    pub sigma_rad: f64,
    /// The gyro's rate noise density (angle random walk), rad/s/sqrt(Hz): the integrated pitch
    /// wanders as a random walk of `density * sqrt(t)`.
    pub arw_rad_s_rt_hz: f64,
    /// Relative scale error of the gyro (0.01 = 1 %): the pitch's change since the start is
    /// read that much too large.
    pub scale_error: f64,
    /// How late the IMU's readings are against the range sample they are paired with, seconds
    /// (a sample-time misalignment between the two sensors).
    pub lag_s: f64,
}

/// How the accelerometer's world-frame linear acceleration is corrupted (`None` in
/// [`NoiseConfig::accel`]: the device has no accelerometer output).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct AccelNoise {
    /// White noise on each reading, m/s^2.
    pub sigma_m_s2: f64,
    /// Constant bias `[forward, up]`, m/s^2.
    pub bias_m_s2: [f64; 2],
}

/// A MEMS IMU part, by its datasheet's gyro noise density.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum ImuPart {
    /// Bosch BMI160 (0.007 deg/s/sqrt(Hz); the phone of the hand-imu traces).
    Bmi160,
    /// Bosch BMI088 (0.014 deg/s/sqrt(Hz)).
    Bmi088,
    /// TDK InvenSense ICM-42688-P (0.0028 deg/s/sqrt(Hz)).
    Icm42688,
}

impl ImuPart {
    /// All of them.
    pub const ALL: [ImuPart; 3] = [ImuPart::Bmi160, ImuPart::Bmi088, ImuPart::Icm42688];

    /// Gyro rate noise density, rad/s/sqrt(Hz).
    pub fn gyro_density_rad_s_rt_hz(self) -> f64 {
        match self {
            ImuPart::Bmi160 => 0.007f64,
            ImuPart::Bmi088 => 0.014,
            ImuPart::Icm42688 => 0.0028,
        }
        .to_radians()
    }

    /// Name, as on the command line.
    pub fn name(self) -> &'static str {
        match self {
            ImuPart::Bmi160 => "bmi160",
            ImuPart::Bmi088 => "bmi088",
            ImuPart::Icm42688 => "icm42688",
        }
    }

    /// Parse a name.
    pub fn parse(text: &str) -> Option<ImuPart> {
        ImuPart::ALL.into_iter().find(|p| p.name() == text)
    }
}

/// All measurement noise of a simulated run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NoiseConfig {
    /// Range noise model.
    pub range: RangeNoise,
    /// Probability that a sample is a spurious return.
    pub outlier_rate: f64,
    /// Probability that a sample has no return although the surface is in range.
    pub dropout_rate: f64,
    /// Pitch reading noise.
    pub pitch: PitchNoise,
    /// Accelerometer noise; `None` when the samples carry no acceleration.
    pub accel: Option<AccelNoise>,
    /// Seed of the noise (independent of the motion's seed).
    pub seed: u64,
}

impl NoiseConfig {
    /// No noise at all.
    pub const EXACT: NoiseConfig = NoiseConfig {
        range: RangeNoise::Exact,
        outlier_rate: 0.0,
        dropout_rate: 0.0,
        pitch: PitchNoise {
            bias_rad_s: 0.0,
            sigma_rad: 0.0,
            arw_rad_s_rt_hz: 0.0,
            scale_error: 0.0,
            lag_s: 0.0,
        },
        accel: None,
        seed: 0,
    };

    /// Check the ranges of every field.
    pub fn validate(&self) -> Result<(), SimError> {
        self.check().map_err(|m| SimError::invalid("noise", m))
    }

    fn check(&self) -> Result<(), String> {
        for (n, v) in [("outlier rate", self.outlier_rate), ("dropout rate", self.dropout_rate)] {
            if !(0.0..=0.5).contains(&v) {
                return Err(format!("{n} {v} must be in 0..=0.5"));
            }
        }
        match self.range {
            RangeNoise::Exact => {}
            RangeNoise::Camera { sensor, sigma_px, .. } => {
                sensor.validate().map_err(|e| e.to_string())?;
                if !(0.0..=50.0).contains(&sigma_px) {
                    return Err(format!("camera noise {sigma_px} px must be in 0..=50"));
                }
            }
            RangeNoise::Lidar { sigma_m, relative } => {
                if !(0.0..=1.0).contains(&sigma_m) || !(0.0..=0.5).contains(&relative) {
                    return Err(format!("lidar noise {sigma_m} m + {relative} of range is out of bounds"));
                }
            }
        }
        let p = self.pitch;
        if !p.bias_rad_s.is_finite() || !(p.sigma_rad >= 0.0) || !(p.arw_rad_s_rt_hz >= 0.0) {
            return Err("pitch noise must be finite and non-negative".into());
        }
        if !(p.scale_error.abs() <= 0.1) || !(p.lag_s.abs() <= 0.1) {
            return Err("gyro scale error must be within 10 % and the IMU's lag within 100 ms".into());
        }
        if let Some(a) = self.accel
            && !(a.sigma_m_s2 >= 0.0 && a.sigma_m_s2 <= 10.0 && a.bias_m_s2.iter().all(|b| b.abs() <= 10.0))
        {
            return Err("accelerometer noise and bias must be within 0..=10 m/s^2".into());
        }
        Ok(())
    }
}

/// A seeded noise source applying a [`NoiseConfig`] sample by sample.
#[derive(Clone, Debug)]
pub struct Noise {
    cfg: NoiseConfig,
    rng: ChaCha8Rng,
    /// The IMU's own stream (so that adding an accelerometer leaves the range noise as it was).
    imu_rng: ChaCha8Rng,
    max_range_m: f64,
    /// Gyro random walk so far, radians, and the time it was last advanced.
    walk: (f64, Option<f64>),
    /// True pitch at the first reading (the scale error applies to the change since).
    pitch0: Option<f64>,
}

impl Noise {
    /// A new source; `max_range_m` bounds the spurious returns.
    pub fn new(cfg: NoiseConfig, max_range_m: f64) -> Noise {
        Noise {
            rng: ChaCha8Rng::seed_from_u64(cfg.seed ^ 0x006e_6f69_7365),
            imu_rng: ChaCha8Rng::seed_from_u64(cfg.seed ^ 0x0069_6d75),
            cfg,
            max_range_m,
            walk: (0.0, None),
            pitch0: None,
        }
    }

    fn gauss(&mut self) -> f64 {
        StandardNormal.sample(&mut self.rng)
    }

    /// The measured range for a true range (`None` = no return in truth). Draws the same number
    /// of random numbers whatever the outcome, so one sample's outcome never shifts the noise of
    /// the next.
    pub fn range(&mut self, true_range_m: Option<f64>) -> Option<f64> {
        let (u_drop, u_out, u_pos, g) =
            (self.rng.random::<f64>(), self.rng.random::<f64>(), self.rng.random::<f64>(), self.gauss());
        if u_out < self.cfg.outlier_rate {
            return Some(self.spurious(u_pos));
        }
        let r = true_range_m?;
        if u_drop < self.cfg.dropout_rate {
            return None;
        }
        match self.cfg.range {
            RangeNoise::Exact => Some(r),
            RangeNoise::Camera { sensor, sigma_px, quantise } => {
                let mut px = sensor.offset_px(r) + sigma_px * g;
                if quantise {
                    px = px.round();
                }
                sensor.range_from_offset_px(px).filter(|&m| m <= self.max_range_m * 1.5)
            }
            RangeNoise::Lidar { sigma_m, relative } => Some((r + (sigma_m + relative * r) * g).max(0.0)),
        }
    }

    /// A spurious return: uniform on the usable part of the camera's sensor, or uniform in range
    /// for a lidar.
    fn spurious(&self, u: f64) -> f64 {
        match self.cfg.range {
            RangeNoise::Camera { sensor, .. } => {
                let near = sensor.offset_px(sensor.nearest_range_m().max(0.2));
                let far = sensor.offset_px(self.max_range_m);
                let px = far + u * (near - far);
                sensor.range_from_offset_px(px).unwrap_or(self.max_range_m)
            }
            _ => 0.2 + u * (self.max_range_m - 0.2),
        }
    }

    /// The measured pitch at time `t_s` for a true pitch (taken at the IMU's time, see
    /// [`PitchNoise::lag_s`]): the true pitch with the gyro's scale error on its change since
    /// the first reading, its bias integrated into a drift, its angle random walk, and white
    /// reading noise. Call in time order.
    pub fn pitch(&mut self, t_s: f64, true_pitch_rad: f64) -> f64 {
        let g = self.gauss();
        let p = self.cfg.pitch;
        let (walk, last) = self.walk;
        let dt = last.map_or(0.0, |l| (t_s - l).max(0.0));
        let step: f64 = StandardNormal.sample(&mut self.imu_rng);
        let walk = walk + p.arw_rad_s_rt_hz * dt.sqrt() * step;
        self.walk = (walk, Some(t_s));
        let p0 = *self.pitch0.get_or_insert(true_pitch_rad);
        true_pitch_rad + p.scale_error * (true_pitch_rad - p0) + p.bias_rad_s * t_s + walk + p.sigma_rad * g
    }

    /// The measured acceleration for a true one, or `None` without an accelerometer.
    pub fn accel(&mut self, true_m_s2: [f64; 2]) -> Option<[f64; 2]> {
        let a = self.cfg.accel?;
        let (g0, g1): (f64, f64) =
            (StandardNormal.sample(&mut self.imu_rng), StandardNormal.sample(&mut self.imu_rng));
        Some([
            true_m_s2[0] + a.bias_m_s2[0] + a.sigma_m_s2 * g0,
            true_m_s2[1] + a.bias_m_s2[1] + a.sigma_m_s2 * g1,
        ])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn camera(sigma_px: f64, quantise: bool) -> NoiseConfig {
        NoiseConfig {
            range: RangeNoise::Camera { sensor: Sensor::PROTOTYPE, sigma_px, quantise },
            ..NoiseConfig::EXACT
        }
    }

    fn std_at(cfg: NoiseConfig, r: f64) -> f64 {
        let mut n = Noise::new(cfg, 8.0);
        let v: Vec<f64> = (0..20000).map(|_| n.range(Some(r)).unwrap() - r).collect();
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        (v.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / v.len() as f64).sqrt()
    }

    #[test]
    fn camera_noise_grows_like_eq12() {
        let s = Sensor::PROTOTYPE;
        for r in [1.0, 2.0, 3.0] {
            let sd = std_at(camera(0.25, false), r);
            let expect = 0.25 * s.range_step_m(r);
            assert!((sd / expect - 1.0).abs() < 0.05, "{r}: {sd} vs {expect}");
        }
        // Whole-pixel rounding of a wide noise spreads like the quantisation law.
        let sd = std_at(camera(0.0, true), 2.0);
        assert!(sd < 1e-12, "rounding alone is deterministic");
    }

    #[test]
    fn lidar_noise_and_rates() {
        let cfg = NoiseConfig {
            range: RangeNoise::Lidar { sigma_m: 0.01, relative: 0.005 },
            outlier_rate: 0.1,
            dropout_rate: 0.2,
            ..NoiseConfig::EXACT
        };
        let mut n = Noise::new(cfg, 8.0);
        let out: Vec<Option<f64>> = (0..20000).map(|_| n.range(Some(2.0))).collect();
        let none = out.iter().filter(|r| r.is_none()).count() as f64 / 20000.0;
        assert!((none - 0.9 * 0.2).abs() < 0.015, "{none}");
        let far = out.iter().flatten().filter(|r| (**r - 2.0).abs() > 0.2).count() as f64 / 20000.0;
        assert!((far - 0.1 * 0.95).abs() < 0.015, "{far}");
        assert!(cfg.validate().is_ok());
        assert!(NoiseConfig { outlier_rate: 2.0, ..cfg }.validate().is_err());
    }
}
