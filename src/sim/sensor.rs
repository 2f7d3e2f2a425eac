//! The joint sensors as the real arm reports them: the torque each actuator applies, low-pass
//! filtered, plus a per-episode bias, a slowly drifting model error and white noise, quantised;
//! joint velocities scaled like the driver's (`real_cuts.md` §4: 1.04–1.10 × dq/dt). Noise
//! levels come from the real data's parked periods (std per joint, N·m: 0.034, 0.051, 0.044,
//! 0.017, 0.015, 0.020).

use rand::Rng;
use rand_distr::{Distribution, StandardNormal};

/// Sampled sensor behaviour of one episode.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SensorSample {
    /// White noise std per joint, N·m.
    pub torque_noise_nm: [f64; 6],
    /// Further white noise of a running arm, N·m (in quadrature with `torque_noise_nm`).
    #[serde(default)]
    pub torque_noise_running_nm: [f64; 6],
    /// Growth of that noise with the joint's speed, N·m per rad/s.
    #[serde(default)]
    pub torque_noise_per_speed: [f64; 6],
    /// Constant bias per joint, N·m.
    pub torque_bias_nm: [f64; 6],
    /// Std of the slowly varying model error per joint, N·m.
    pub torque_drift_nm: [f64; 6],
    /// Correlation time of the model error, s.
    pub torque_drift_corr_s: f64,
    /// Quantisation step of the torque reading, N·m (0 = none).
    pub torque_quantization_nm: f64,
    /// Cut-off of the torque sensor's first-order low-pass, Hz.
    pub torque_filter_hz: f64,
    /// Reported velocity / true velocity.
    pub velocity_scale: f64,
    /// Velocity noise std once a joint moves (reached at 0.02 rad/s, zero at rest: the real
    /// driver reports exactly 0 for a still joint), rad/s.
    #[serde(default)]
    pub velocity_noise_rad_per_s: [f64; 6],
    /// Further velocity noise std per rad/s of joint speed.
    #[serde(default)]
    pub velocity_noise_per_speed: [f64; 6],
    /// Reading reported as exactly 0 when within ±this band, rad/s.
    #[serde(default)]
    pub velocity_dead_band_rad_per_s: [f64; 6],
    /// Velocity noise of a joint that stands still, rad/s: the least std of the reading at any
    /// speed (the real driver reads a still joint as 0 or about ±0.01 rad/s).
    #[serde(default)]
    pub velocity_noise_floor_rad_per_s: [f64; 6],
}

impl SensorSample {
    /// The expected reading: these sensors without their random parts (white noise and the
    /// drifting model error); bias, filter, velocity scale, dead band and quantisation stay.
    pub fn expected(&self) -> SensorSample {
        SensorSample {
            torque_noise_nm: [0.0; 6],
            torque_noise_running_nm: [0.0; 6],
            torque_noise_per_speed: [0.0; 6],
            torque_drift_nm: [0.0; 6],
            velocity_noise_rad_per_s: [0.0; 6],
            velocity_noise_per_speed: [0.0; 6],
            velocity_noise_floor_rad_per_s: [0.0; 6],
            ..self.clone()
        }
    }
}

/// Sensor state.
#[derive(Clone, Debug)]
pub struct Sensors {
    /// Parameters.
    pub params: SensorSample,
    filtered: Option<[f64; 6]>,
    drift: [f64; 6],
}

impl Sensors {
    /// Fresh sensors.
    pub fn new(params: SensorSample) -> Sensors {
        Sensors { params, filtered: None, drift: [0.0; 6] }
    }

    /// Feeds the applied torque of one physics step.
    pub fn update<R: Rng + ?Sized>(&mut self, tau_nm: &[f64; 6], dt_s: f64, rng: &mut R) {
        let a = 1.0 - (-2.0 * std::f64::consts::PI * self.params.torque_filter_hz * dt_s).exp();
        let f = self.filtered.get_or_insert(*tau_nm);
        for i in 0..6 {
            f[i] += a * (tau_nm[i] - f[i]);
        }
        let b = drift_decay(dt_s, self.params.torque_drift_corr_s);
        for i in 0..6 {
            let xi: f64 = StandardNormal.sample(rng);
            self.drift[i] = b * self.drift[i] + (1.0 - b * b).sqrt() * xi;
        }
    }

    /// One torque reading at joint speeds `qd` (rad/s), N·m.
    pub fn read_torque<R: Rng + ?Sized>(&self, qd: &[f64; 6], rng: &mut R) -> [f64; 6] {
        let p = &self.params;
        let f = self.filtered.unwrap_or([0.0; 6]);
        let mut out = [0.0; 6];
        for i in 0..6 {
            let xi: f64 = StandardNormal.sample(rng);
            let running = p.torque_noise_running_nm[i] + p.torque_noise_per_speed[i] * qd[i].abs();
            let std = if running > 0.0 { p.torque_noise_nm[i].hypot(running) } else { p.torque_noise_nm[i] };
            let v = f[i] + p.torque_bias_nm[i] + p.torque_drift_nm[i] * self.drift[i] + std * xi;
            out[i] = if p.torque_quantization_nm > 0.0 { (v / p.torque_quantization_nm).round() * p.torque_quantization_nm } else { v };
        }
        out
    }

    /// One velocity reading, rad/s: scaled like the driver's, with speed-dependent noise
    /// (no draw when the scenario sets no velocity noise), and reported as exactly 0 within the
    /// dead band (the real driver's still joints, even mid-motion: `velocity_dead_band_rad_per_s`).
    pub fn read_velocity<R: Rng + ?Sized>(&self, qd: &[f64; 6], rng: &mut R) -> [f64; 6] {
        let p = &self.params;
        let noisy = p.velocity_noise_rad_per_s.iter().chain(&p.velocity_noise_per_speed).chain(&p.velocity_noise_floor_rad_per_s).any(|v| *v > 0.0);
        std::array::from_fn(|i| {
            let mut v = qd[i] * p.velocity_scale;
            if noisy {
                let xi: f64 = StandardNormal.sample(rng);
                let std = (p.velocity_noise_rad_per_s[i] * (qd[i].abs() / 0.02).min(1.0) + p.velocity_noise_per_speed[i] * qd[i].abs()).max(p.velocity_noise_floor_rad_per_s[i]);
                v += std * xi;
            }
            if v.abs() < p.velocity_dead_band_rad_per_s[i] {
                0.0
            } else {
                v
            }
        })
    }
}

/// How much of the drifting model error (a unit Ornstein–Uhlenbeck process of correlation time
/// `corr_s`) is still there after `dt_s`: its correlation over that time. Over rows `dt_s` apart
/// its changes have `sqrt(E[Δ²] / 2) = sqrt(1 − drift_decay(dt_s, corr_s))`.
pub fn drift_decay(dt_s: f64, corr_s: f64) -> f64 {
    (-dt_s / corr_s.max(1e-6)).exp()
}
