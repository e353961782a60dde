//! Simulated sensors of the IUB rescue robots (paper, section 4.1): wheel odometry with noise,
//! bias and slip, a miscalibrated compass fused into the heading, and a Hokuyo PB9-11-like
//! laser scanner with quantisation, noise, spurious readings and dropouts.
//!
//! Every parameter is in the scenario file (`[sensors]`, per robot `[robots.sensors]`); the
//! defaults are the paper's values where it gives them (162° in 91 beams, 3 m, 1 cm). All
//! randomness comes from per-robot, per-sensor [`ChaCha8Rng`] streams derived from the
//! scenario seed ([`sensor_rng`]), and transcendental functions come from `libm`, so a seed
//! means the same readings on every machine.

use crate::geometry::{Pose2, wrap_angle};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rapier2d::prelude::{QueryPipeline, Ray, Vector};
use serde::Deserialize;

/// Which sensor a random stream belongs to (see [`sensor_rng`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stream {
    /// Odometry noise.
    Odometry = 0,
    /// Compass noise.
    Compass = 1,
    /// Laser noise, spurious readings, dropouts.
    Laser = 2,
    /// The robot's controller (random back-off turns).
    Controller = 3,
}

/// The random stream of one sensor of one robot: ChaCha8 seeded with `seed`, stream number
/// `robot · 16 + sensor`. Independent of every other robot and sensor.
pub fn sensor_rng(seed: u64, robot: usize, sensor: Stream) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(robot as u64 * 16 + sensor as u64);
    rng
}

/// A standard normal sample (Box–Muller with `libm`, portable bit for bit).
pub fn standard_normal(rng: &mut ChaCha8Rng) -> f64 {
    // u1 in (0, 1]: never 0, so the logarithm is finite.
    let u1 = 1.0 - rng.random::<f64>();
    let u2 = rng.random::<f64>();
    libm::sqrt(-2.0 * libm::log(u1)) * libm::cos(2.0 * std::f64::consts::PI * u2)
}

/// A normal sample with standard deviation `sigma` (no draw when `sigma` is 0).
pub fn normal(rng: &mut ChaCha8Rng, sigma: f64) -> f64 {
    if sigma > 0.0 {
        sigma * standard_normal(rng)
    } else {
        0.0
    }
}

/// All sensor parameters of one robot.
#[derive(Debug, Clone, PartialEq, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct SensorParams {
    /// Wheel odometry.
    pub odometry: OdometryParams,
    /// Compass.
    pub compass: CompassParams,
    /// Laser scanner.
    pub laser: LaserParams,
}

/// Wheel odometry parameters.
///
/// Per physics step the wheels measure the true forward motion `d` (metres) and rotation `Δθ`
/// (radians) of the body — lateral motion (being pushed sideways) is not sensed — through
/// wheels whose radii differ by `wheel_radius_bias`, then Gaussian noise is added whose
/// *variance* grows linearly with the distance and rotation, so that after driving `D` metres
/// straight the error's standard deviation is `trans_noise·√D` metres and
/// `rot_noise_per_dist·√D` radians, independent of the step size.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OdometryParams {
    /// σ of the distance error per √metre driven, m/√m.
    pub trans_noise: f64,
    /// σ of the heading error per √radian turned, rad/√rad.
    pub rot_noise_per_rot: f64,
    /// σ of the heading error per √metre driven, rad/√m.
    pub rot_noise_per_dist: f64,
    /// Systematic bias: (r_right − r_left) / r_nominal of the wheel radii. Positive makes
    /// the odometry heading drift clockwise by about `wheel_radius_bias / track` radians per
    /// metre driven straight.
    pub wheel_radius_bias: f64,
    /// Noise multiplier while the body touches a wall or another robot (wheel slip), ≥ 1.
    pub contact_slip_factor: f64,
}

impl Default for OdometryParams {
    fn default() -> Self {
        OdometryParams {
            trans_noise: 0.01,
            rot_noise_per_rot: 0.01,
            rot_noise_per_dist: 0.01,
            wheel_radius_bias: 0.003,
            contact_slip_factor: 4.0,
        }
    }
}

/// Compass parameters: reading = true heading + `offset_deg` + N(0, `noise_deg`), fused into
/// the odometry heading at laser rate by a complementary filter:
/// `θ̂ ← θ̂ + weight · wrap(compass − θ̂)`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CompassParams {
    /// Constant calibration offset, degrees (the paper's Fig. 6 "differently calibrated").
    pub offset_deg: f64,
    /// σ of the reading noise, degrees.
    pub noise_deg: f64,
    /// Weight of each compass reading in the heading estimate, in [0, 1]; 0 = odometry only.
    pub weight: f64,
}

impl Default for CompassParams {
    fn default() -> Self {
        CompassParams {
            offset_deg: 0.0,
            noise_deg: 2.0,
            weight: 0.1,
        }
    }
}

/// Laser scanner parameters, after the Hokuyo PB9-11 (paper, section 4.1 and Fig. 4).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LaserParams {
    /// Field of view, degrees, centred on the robot's heading.
    pub fov_deg: f64,
    /// Number of beams, evenly spread over the field of view (ends included).
    pub beams: usize,
    /// Maximum range, metres; no return beyond it.
    pub max_range_m: f64,
    /// Range quantisation, metres (the PB9-11's 1 cm).
    pub quantisation_m: f64,
    /// σ of the Gaussian range noise, metres.
    pub range_noise_m: f64,
    /// Per-beam probability of a spurious reading: a uniformly random short return.
    pub spurious_prob: f64,
    /// Per-beam probability of a dropout: no return although something is in range.
    pub dropout_prob: f64,
    /// Mounting position ahead of the robot's centre, metres (on the centre line).
    pub mount_x_m: f64,
}

impl Default for LaserParams {
    fn default() -> Self {
        LaserParams {
            fov_deg: 162.0,
            beams: 91,
            max_range_m: 3.0,
            quantisation_m: 0.01,
            range_noise_m: 0.01,
            spurious_prob: 0.01,
            dropout_prob: 0.005,
            mount_x_m: 0.1,
        }
    }
}

/// The odometry of one robot: integrates measured wheel motion into a pose estimate.
#[derive(Debug, Clone)]
pub struct Odometry {
    params: OdometryParams,
    track_m: f64,
    rng: ChaCha8Rng,
    /// Current estimate, in the robot's estimation frame.
    pub estimate: Pose2,
}

impl Odometry {
    /// Odometry starting at `start` (in the estimation frame) for wheels `track_m` apart.
    pub fn new(params: OdometryParams, track_m: f64, start: Pose2, rng: ChaCha8Rng) -> Self {
        Odometry {
            params,
            track_m,
            rng,
            estimate: start,
        }
    }

    /// The wheel measurement of a true body motion of `forward` metres and `dtheta`
    /// radians (in the robot's frame), with bias and noise: returns the measured
    /// `(distance, rotation)`.
    pub fn measure(&mut self, forward: f64, dtheta: f64, in_contact: bool) -> (f64, f64) {
        let p = &self.params;
        let b = self.track_m;
        let s_l = forward - dtheta * b / 2.0;
        let s_r = forward + dtheta * b / 2.0;
        // Encoders count rotations of the true wheels; the robot multiplies by the nominal radius.
        let s_l = s_l / (1.0 - p.wheel_radius_bias / 2.0);
        let s_r = s_r / (1.0 + p.wheel_radius_bias / 2.0);
        let mut d = (s_l + s_r) / 2.0;
        let mut r = (s_r - s_l) / b;
        let f = if in_contact {
            p.contact_slip_factor
        } else {
            1.0
        };
        let (ad, ar) = (forward.abs(), dtheta.abs());
        d += normal(&mut self.rng, f * p.trans_noise * libm::sqrt(ad));
        let var_r = p.rot_noise_per_rot * p.rot_noise_per_rot * ar
            + p.rot_noise_per_dist * p.rot_noise_per_dist * ad;
        r += normal(&mut self.rng, f * libm::sqrt(var_r));
        (d, r)
    }

    /// Integrates one step of true body motion (see [`Odometry::measure`]).
    pub fn step(&mut self, forward: f64, dtheta: f64, in_contact: bool) {
        let (d, r) = self.measure(forward, dtheta, in_contact);
        let e = &mut self.estimate;
        let mid = e.theta + r / 2.0;
        e.x += d * libm::cos(mid);
        e.y += d * libm::sin(mid);
        e.theta = wrap_angle(e.theta + r);
    }

    /// Fuses a compass reading (radians, in the estimation frame) with `weight` in [0, 1].
    pub fn fuse_heading(&mut self, compass: f64, weight: f64) {
        let e = &mut self.estimate;
        e.theta = wrap_angle(e.theta + weight * wrap_angle(compass - e.theta));
    }
}

/// A compass with a constant calibration offset and Gaussian noise.
#[derive(Debug, Clone)]
pub struct Compass {
    /// Offset, radians.
    pub offset: f64,
    /// Noise σ, radians.
    pub sigma: f64,
    /// Fusion weight in [0, 1].
    pub weight: f64,
    rng: ChaCha8Rng,
}

impl Compass {
    /// A compass from its parameters.
    pub fn new(p: &CompassParams, rng: ChaCha8Rng) -> Self {
        Compass {
            offset: p.offset_deg.to_radians(),
            sigma: p.noise_deg.to_radians(),
            weight: p.weight,
            rng,
        }
    }

    /// The circular mean of `n` ≥ 1 readings at a constant true heading (radians).
    pub fn read_mean(&mut self, true_heading: f64, n: usize) -> f64 {
        let (mut s, mut c) = (0.0, 0.0);
        for _ in 0..n.max(1) {
            let r = self.read(true_heading);
            s += libm::sin(r);
            c += libm::cos(r);
        }
        libm::atan2(s, c)
    }

    /// A reading for a true heading (radians): `wrap(θ + offset + noise)`.
    pub fn read(&mut self, true_heading: f64) -> f64 {
        wrap_angle(true_heading + self.offset + normal(&mut self.rng, self.sigma))
    }
}

/// The laser scanner: beam geometry precomputed, readings written into a reused buffer.
#[derive(Debug, Clone)]
pub struct Laser {
    /// Its parameters.
    pub params: LaserParams,
    /// Beam directions in the sensor frame: (cos, sin) of each beam angle.
    dirs: Vec<[f64; 2]>,
    /// Beam angles in the sensor frame, radians.
    angles: Vec<f64>,
    rng: ChaCha8Rng,
}

impl Laser {
    /// A laser from its parameters (`beams` ≥ 1, validated by the scenario).
    pub fn new(params: LaserParams, rng: ChaCha8Rng) -> Self {
        let n = params.beams.max(1);
        let fov = params.fov_deg.to_radians();
        let angles: Vec<f64> = (0..n)
            .map(|k| {
                if n == 1 {
                    0.0
                } else {
                    -fov / 2.0 + fov * k as f64 / (n - 1) as f64
                }
            })
            .collect();
        let dirs = angles
            .iter()
            .map(|&a| [libm::cos(a), libm::sin(a)])
            .collect();
        Laser {
            params,
            dirs,
            angles,
            rng,
        }
    }

    /// Beam angles in the sensor frame, radians, counter-clockwise from straight ahead.
    pub fn angles(&self) -> &[f64] {
        &self.angles
    }

    /// Beam directions (cos, sin) in the sensor frame.
    pub fn directions(&self) -> &[[f64; 2]] {
        &self.dirs
    }

    /// The pose of the sensor for a robot at `robot` (any frame).
    pub fn sensor_pose(&self, robot: &Pose2) -> Pose2 {
        crate::sim::compose(robot, &Pose2::new(self.params.mount_x_m, 0.0, 0.0))
    }

    /// Scans from the true sensor pose `sensor` (world frame) against `qp` (which must
    /// exclude the robot's own body): `out[k]` is the measured range of beam `k` in metres,
    /// or `None` for no return (nothing within range, or a dropout).
    pub fn scan(&mut self, qp: &QueryPipeline, sensor: &Pose2, out: &mut Vec<Option<f64>>) {
        out.clear();
        let p = self.params.clone();
        let q = p.quantisation_m;
        let (s, c) = (libm::sin(sensor.theta), libm::cos(sensor.theta));
        let origin = Vector::new(sensor.x as f32, sensor.y as f32);
        for d in &self.dirs {
            let dir = Vector::new((c * d[0] - s * d[1]) as f32, (s * d[0] + c * d[1]) as f32);
            let hit = qp.cast_ray(&Ray::new(origin, dir), p.max_range_m as f32, true);
            let reading = match hit {
                Some((_, toi)) => {
                    let u = self.rng.random::<f64>();
                    if u < p.dropout_prob {
                        None
                    } else if u < p.dropout_prob + p.spurious_prob {
                        Some(quantise(self.rng.random::<f64>() * toi as f64, q))
                    } else {
                        let r = toi as f64 + normal(&mut self.rng, p.range_noise_m);
                        let r = quantise(r, q);
                        (r < p.max_range_m).then_some(r)
                    }
                }
                None => {
                    // A spurious short return can also appear in open space.
                    let u = self.rng.random::<f64>();
                    (u < p.spurious_prob)
                        .then(|| quantise(self.rng.random::<f64>() * p.max_range_m, q))
                }
            };
            out.push(reading);
        }
    }
}

/// Rounds a range to a multiple of `q` metres (no rounding if `q` is 0), never negative.
fn quantise(r: f64, q: f64) -> f64 {
    let r = if q > 0.0 { libm::round(r / q) * q } else { r };
    r.max(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_differ_and_repeat() {
        let a: Vec<f64> = (0..4)
            .map({
                let mut r = sensor_rng(7, 0, Stream::Laser);
                move |_| r.random()
            })
            .collect();
        let b: Vec<f64> = (0..4)
            .map({
                let mut r = sensor_rng(7, 0, Stream::Laser);
                move |_| r.random()
            })
            .collect();
        let c: f64 = sensor_rng(7, 1, Stream::Laser).random();
        assert_eq!(a, b);
        assert_ne!(a[0], c);
    }

    #[test]
    fn normal_has_unit_variance() {
        let mut r = sensor_rng(1, 0, Stream::Odometry);
        let n = 20000;
        let xs: Vec<f64> = (0..n).map(|_| standard_normal(&mut r)).collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        assert!(
            mean.abs() < 0.03 && (var - 1.0).abs() < 0.05,
            "{mean} {var}"
        );
    }

    #[test]
    fn wheel_bias_drifts_clockwise_by_bias_over_track() {
        let p = OdometryParams {
            trans_noise: 0.0,
            rot_noise_per_rot: 0.0,
            rot_noise_per_dist: 0.0,
            wheel_radius_bias: 0.01,
            contact_slip_factor: 1.0,
        };
        let mut o = Odometry::new(p, 0.35, Pose2::IDENTITY, sensor_rng(0, 0, Stream::Odometry));
        for _ in 0..600 {
            o.step(0.005, 0.0, false); // 3 m straight
        }
        let expected = -0.01 / 0.35 * 3.0;
        assert!(
            (o.estimate.theta - expected).abs() < 0.01 * expected.abs(),
            "{} vs {expected}",
            o.estimate.theta
        );
        // Turning in place is measured almost exactly.
        let (_, r) = o.measure(0.0, 0.1, false);
        assert!((r - 0.1).abs() < 1e-5);
    }

    #[test]
    fn noise_variance_grows_with_distance_not_steps() {
        let p = OdometryParams {
            trans_noise: 0.05,
            rot_noise_per_rot: 0.0,
            rot_noise_per_dist: 0.03,
            wheel_radius_bias: 0.0,
            contact_slip_factor: 1.0,
        };
        let spread = |dist: f64, steps: usize| {
            let mut hs = Vec::new();
            let mut xs = Vec::new();
            for seed in 0..300 {
                let mut o = Odometry::new(
                    p.clone(),
                    0.35,
                    Pose2::IDENTITY,
                    sensor_rng(seed, 0, Stream::Odometry),
                );
                for _ in 0..steps {
                    o.step(dist / steps as f64, 0.0, false);
                }
                hs.push(o.estimate.theta);
                xs.push(o.estimate.x - dist);
            }
            let sd = |v: &[f64]| (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt();
            (sd(&hs), sd(&xs))
        };
        let (h1, x1) = spread(1.0, 100);
        let (h4, x4) = spread(4.0, 400);
        let (h4b, _) = spread(4.0, 100);
        assert!((h1 - 0.03).abs() < 0.006, "{h1}");
        assert!((x1 - 0.05).abs() < 0.01, "{x1}");
        assert!((h4 / h1 - 2.0).abs() < 0.35, "{h4} / {h1}");
        assert!((x4 / x1 - 2.0).abs() < 0.35, "{x4} / {x1}");
        assert!(
            (h4b / h4 - 1.0).abs() < 0.2,
            "step size must not matter: {h4b} {h4}"
        );
    }

    #[test]
    fn compass_offset_and_fusion() {
        let p = CompassParams {
            offset_deg: 10.0,
            noise_deg: 0.0,
            weight: 0.5,
        };
        let mut c = Compass::new(&p, sensor_rng(0, 0, Stream::Compass));
        assert!((c.read(0.2) - (0.2 + 10f64.to_radians())).abs() < 1e-12);
        let mut o = Odometry::new(
            OdometryParams::default(),
            0.3,
            Pose2::IDENTITY,
            sensor_rng(0, 0, Stream::Odometry),
        );
        o.fuse_heading(0.4, 0.5);
        assert!((o.estimate.theta - 0.2).abs() < 1e-12);
    }
}
