//! Virtual leaders (Table 2, docs/paper.md §3): a position path p(t) with exact first and second
//! derivatives, and the attitude taken from the velocity,
//!
//! ```text
//! ψ = atan2(ẏ, ẋ),     θ = arctan( ż / √(ẋ² + ẏ²) )          (as printed, docs/paper.md §3)
//! ψ̇ = (ẋ ÿ − ẏ ẍ) / (ẋ² + ẏ²),     θ̇ = (z̈ h − ż ḣ) / (h² + ż²),  h = √(ẋ² + ẏ²),  ḣ = (ẋẍ + ẏÿ)/h
//! ```
//! φ = [x, y, z, θ, ψ] and φ̇ are what a leader broadcasts to its out-neighbours.

use crate::{CoreError, Vec3, Vec5};
use serde::{Deserialize, Serialize};

/// One sample of a position path: p, ṗ, p̈ in the earth frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathSample {
    /// Position [x, y, z] (m, NED).
    pub p: Vec3,
    /// Velocity (m/s).
    pub v: Vec3,
    /// Acceleration (m/s²).
    pub a: Vec3,
}

/// A leader's position path with exact derivatives.
pub trait Path: Send + Sync + std::fmt::Debug {
    /// p(t), ṗ(t), p̈(t).
    fn sample(&self, t: f64) -> PathSample;

    /// p(t) alone, `sample(t).p` bit for bit (a path may compute it without its derivatives).
    fn position(&self, t: f64) -> Vec3 {
        self.sample(t).p
    }

    /// A key that two paths share only if their ṗ(t) and p̈(t) are the same bit for bit at
    /// every t: leaders moving as one formation, offset from each other. `None` (the default):
    /// the path shares its motion with none.
    fn motion_key(&self) -> Option<String> {
        None
    }
}

/// One axis of the form c + v·t + A·sin(ω t + φ0): the shape of every Table 2 trajectory.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct SineAxis {
    /// Offset c (m).
    #[serde(default)]
    pub offset: f64,
    /// Constant rate v (m/s).
    #[serde(default)]
    pub rate: f64,
    /// Amplitude A (m).
    #[serde(default)]
    pub amplitude: f64,
    /// Angular frequency ω (rad/s).
    #[serde(default)]
    pub omega: f64,
    /// Phase φ0 (rad).
    #[serde(default)]
    pub phase: f64,
}

impl SineAxis {
    /// (value, first derivative, second derivative) at t.
    #[inline]
    pub fn eval(&self, t: f64) -> (f64, f64, f64) {
        if self.amplitude == 0.0 {
            // a line: no trigonometry (most axes of Table 2 are)
            return (self.offset + self.rate * t, self.rate, 0.0);
        }
        let (s, c) = (self.omega * t + self.phase).sin_cos();
        let a = self.amplitude;
        let w = self.omega;
        (
            self.offset + self.rate * t + a * s,
            self.rate + a * w * c,
            -a * w * w * s,
        )
    }

    /// The value at t alone: `eval(t).0` bit for bit.
    #[inline]
    pub fn position(&self, t: f64) -> f64 {
        if self.amplitude == 0.0 {
            return self.offset + self.rate * t;
        }
        // (`sin_cos` is `sin` and `cos`: the same sine)
        let s = (self.omega * t + self.phase).sin();
        self.offset + self.rate * t + self.amplitude * s
    }

    /// What its derivatives depend on (all but the offset), as bits: a [`Path::motion_key`]
    /// part.
    pub fn motion_key(&self) -> String {
        let bits = [self.rate, self.amplitude, self.omega, self.phase].map(f64::to_bits);
        format!("S{bits:x?}")
    }
}

/// A path whose x, y, z are each a [`SineAxis`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SinePath {
    /// x(t)
    pub x: SineAxis,
    /// y(t)
    pub y: SineAxis,
    /// z(t)
    pub z: SineAxis,
}

impl Path for SinePath {
    fn sample(&self, t: f64) -> PathSample {
        let (x, vx, ax) = self.x.eval(t);
        let (y, vy, ay) = self.y.eval(t);
        let (z, vz, az) = self.z.eval(t);
        PathSample {
            p: Vec3::new(x, y, z),
            v: Vec3::new(vx, vy, vz),
            a: Vec3::new(ax, ay, az),
        }
    }
}

impl SinePath {
    /// The four leaders of Table 2 (L#6..L#9): x = 0.6t + a, y = 280 sin(πt/560) + b,
    /// z = −0.25t + c with (a, b, c) = (0, 0, 11), (0, 14√3, −31), (21, −7√3, −31), (−21, −7√3, −31).
    pub fn paper_leaders() -> [SinePath; 4] {
        let s3 = 3f64.sqrt();
        let offsets = [
            (0.0, 0.0, 11.0),
            (0.0, 14.0 * s3, -31.0),
            (21.0, -7.0 * s3, -31.0),
            (-21.0, -7.0 * s3, -31.0),
        ];
        offsets.map(|(a, b, c)| SinePath {
            x: SineAxis {
                offset: a,
                rate: 0.6,
                ..Default::default()
            },
            y: SineAxis {
                offset: b,
                amplitude: 280.0,
                omega: std::f64::consts::PI / 560.0,
                ..Default::default()
            },
            z: SineAxis {
                offset: c,
                rate: -0.25,
                ..Default::default()
            },
        })
    }
}

/// What a leader broadcasts: φ = [x, y, z, θ, ψ] and φ̇ ([`LeaderState`]); the same for the
/// in-neighbour leaders of a lane set's followers, lane by lane.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LeaderStateOf<T: crate::lane::Lane> {
    /// φ (earth frame).
    pub phi: crate::lane::Vec5Of<T>,
    /// φ̇.
    pub phi_dot: crate::lane::Vec5Of<T>,
}

/// What one leader broadcasts.
pub type LeaderState = LeaderStateOf<f64>;

/// Smallest horizontal speed √(ẋ² + ẏ²) for which the heading is defined (m/s).
pub const MIN_HORIZONTAL_SPEED: f64 = 1e-9;

/// φ and φ̇ of a path sample (docs/paper.md §3). `psi_prev` unwraps ψ continuously from a previous sample
/// (ψ = atan2 jumps by 2π when the path turns through ±180°).
pub fn leader_state(
    s: &PathSample,
    t: f64,
    psi_prev: Option<f64>,
) -> Result<LeaderState, CoreError> {
    let (vx, vy, vz) = (s.v.x, s.v.y, s.v.z);
    let (ax, ay, az) = (s.a.x, s.a.y, s.a.z);
    let h2 = vx * vx + vy * vy;
    let h = h2.sqrt();
    if h.is_nan() || h < MIN_HORIZONTAL_SPEED {
        return Err(CoreError::VerticalLeader { t });
    }
    let mut psi = vy.atan2(vx);
    if let Some(prev) = psi_prev {
        let tau = std::f64::consts::TAU;
        psi += ((prev - psi) / tau).round() * tau;
    }
    let theta = (vz / h).atan();
    let h_dot = (vx * ax + vy * ay) / h;
    let theta_dot = (az * h - vz * h_dot) / (h2 + vz * vz);
    let psi_dot = (vx * ay - vy * ax) / h2;
    Ok(LeaderState {
        phi: Vec5::new(s.p.x, s.p.y, s.p.z, theta, psi),
        phi_dot: Vec5::new(vx, vy, vz, theta_dot, psi_dot),
    })
}

/// A virtual leader: a path plus the unwrapping memory of its heading.
#[derive(Debug, Clone)]
pub struct Leader {
    path: std::sync::Arc<dyn Path>,
    psi_prev: Option<f64>,
}

impl Leader {
    /// A leader following `path`.
    pub fn new(path: std::sync::Arc<dyn Path>) -> Self {
        Leader {
            path,
            psi_prev: None,
        }
    }

    /// The state at time t, unwrapping ψ against the previous call.
    pub fn state(&mut self, t: f64) -> Result<LeaderState, CoreError> {
        let st = leader_state(&self.path.sample(t), t, self.psi_prev)?;
        self.psi_prev = Some(st.phi[4]);
        Ok(st)
    }

    /// [`Self::state`] at t of a leader whose path moves as `other`'s (the same
    /// [`Path::motion_key`]) and whose every earlier state was taken at the same times as
    /// `other`'s, from `other`'s state at t: its own position, `other`'s attitude and rates
    /// (which depend on ṗ, p̈ and the previous ψ only, all the same bit for bit), without
    /// evaluating the derivatives and the attitude again.
    pub fn state_moving_as(&mut self, t: f64, other: &LeaderState) -> LeaderState {
        let p = self.path.position(t);
        let mut st = *other;
        (st.phi[0], st.phi[1], st.phi[2]) = (p.x, p.y, p.z);
        self.psi_prev = Some(st.phi[4]);
        st
    }

    /// The underlying path.
    pub fn path(&self) -> &dyn Path {
        self.path.as_ref()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A sine axis's value alone is its `eval`'s, bit for bit: lines and sines, at times and
    /// phases where the sine is small, large and negative.
    #[test]
    fn a_sine_axis_position_is_the_value_of_its_eval_bit_for_bit() {
        let mut compared = 0;
        for amplitude in [0.0, 280.0, -3.5, 1e-3] {
            for (omega, phase) in [
                (std::f64::consts::PI / 560.0, 0.0),
                (0.37, 2.0),
                (5.0, -1.0),
            ] {
                let axis = SineAxis {
                    offset: 14.0 * 3f64.sqrt(),
                    rate: -0.25,
                    amplitude,
                    omega,
                    phase,
                };
                for i in 0..2000 {
                    let t = i as f64 * 0.2773;
                    assert_eq!(axis.position(t).to_bits(), axis.eval(t).0.to_bits(), "{t}");
                    compared += 1;
                }
            }
        }
        assert_eq!(compared, 4 * 3 * 2000);
    }

    /// A formation on a circle (every leader at its own offset, the same motion) turns through
    /// ψ = ±π twice: a leader stepped from another's state has its own state bit for bit, and
    /// its own [`Leader::state`] goes on from there as if it had always taken it (its ψ
    /// unwrapped as far).
    #[test]
    fn a_leader_moving_as_another_has_its_own_state_bit_for_bit() {
        let circle = |dx: f64, dy: f64| SinePath {
            x: SineAxis {
                offset: dx,
                amplitude: 40.0,
                omega: 0.05,
                phase: std::f64::consts::FRAC_PI_2,
                ..Default::default()
            },
            y: SineAxis {
                offset: dy,
                amplitude: 40.0,
                omega: 0.05,
                ..Default::default()
            },
            z: SineAxis {
                offset: 3.0,
                rate: 0.1,
                ..Default::default()
            },
        };
        let mut first = Leader::new(std::sync::Arc::new(circle(0.0, 0.0)));
        let mut moving_as = Leader::new(std::sync::Arc::new(circle(7.0, -2.5)));
        let mut alone = Leader::new(std::sync::Arc::new(circle(7.0, -2.5)));
        let bits = |s: &LeaderState| (s.phi.map(f64::to_bits), s.phi_dot.map(f64::to_bits));
        let (mut psi_min, mut psi_max) = (f64::INFINITY, f64::NEG_INFINITY);
        for n in 0..6000 {
            let t = n as f64 * 0.1;
            let lead = first.state(t).unwrap();
            let own = match n < 3000 {
                true => moving_as.state_moving_as(t, &lead),
                false => moving_as.state(t).unwrap(),
            };
            let expected = alone.state(t).unwrap();
            assert_eq!(bits(&own), bits(&expected), "t = {t}");
            (psi_min, psi_max) = (psi_min.min(own.phi[4]), psi_max.max(own.phi[4]));
        }
        // (ω t runs to 30 rad: ψ unwrapped through ±π in both halves)
        assert!(
            psi_max - psi_min > 4.0 * std::f64::consts::TAU,
            "{psi_min} … {psi_max}"
        );
    }

    #[test]
    fn sine_path_derivatives_match_finite_differences() {
        for path in SinePath::paper_leaders() {
            for &t in &[0.0, 37.3, 280.0, 549.0] {
                let h = 1e-4;
                let (sp, s0, sm) = (path.sample(t + h), path.sample(t), path.sample(t - h));
                assert!(((sp.p - sm.p) / (2.0 * h) - s0.v).abs().max() < 1e-7);
                assert!(((sp.v - sm.v) / (2.0 * h) - s0.a).abs().max() < 1e-9);
            }
        }
    }

    #[test]
    fn attitude_rates_match_finite_differences() {
        let path = SinePath::paper_leaders()[1];
        for &t in &[0.0, 100.0, 333.3, 549.0] {
            let h = 1e-3;
            let st = |t| leader_state(&path.sample(t), t, None).unwrap();
            let fd = (st(t + h).phi - st(t - h).phi) / (2.0 * h);
            let err = (fd - st(t).phi_dot).abs().max();
            assert!(err < 1e-8, "φ̇ vs finite difference: {err} at t = {t}");
        }
    }

    /// A path curving on every axis (each a rate plus a sine: ẍ, ÿ, z̈ all non-zero) against
    /// central differences of its position and of φ, and φ at one time by hand.
    #[test]
    fn a_path_curving_in_three_dimensions_has_the_rates_of_its_finite_differences() {
        let axis = |offset, rate, amplitude, omega, phase| SineAxis {
            offset,
            rate,
            amplitude,
            omega,
            phase,
        };
        let path = SinePath {
            x: axis(1.0, 0.8, 3.0, 0.2, 0.3),
            y: axis(-2.0, 0.4, 5.0, 0.13, 1.1),
            z: axis(4.0, -0.3, 2.0, 0.31, -0.4),
        };
        for &t in &[0.0, 3.7, 12.5, 40.0] {
            let h = 1e-4;
            let (sp, s0, sm) = (path.sample(t + h), path.sample(t), path.sample(t - h));
            assert!(
                ((sp.p - sm.p) / (2.0 * h) - s0.v).abs().max() < 1e-7,
                "ṗ at {t}"
            );
            assert!(
                ((sp.v - sm.v) / (2.0 * h) - s0.a).abs().max() < 1e-8,
                "p̈ at {t}"
            );
            assert!(
                s0.a.iter().all(|&a| a.abs() > 1e-3),
                "curving on every axis at {t}"
            );
            let st = |t| leader_state(&path.sample(t), t, None).unwrap();
            let fd = (st(t + h).phi - st(t - h).phi) / (2.0 * h);
            let err = (fd - st(t).phi_dot).abs().max();
            assert!(err < 1e-7, "φ̇ vs finite difference: {err} at t = {t}");
            // φ itself: position, θ = arctan(ż/√(ẋ² + ẏ²)), ψ = atan2(ẏ, ẋ)
            let v = s0.v;
            let want = Vec5::new(
                s0.p.x,
                s0.p.y,
                s0.p.z,
                (v.z / (v.x * v.x + v.y * v.y).sqrt()).atan(),
                v.y.atan2(v.x),
            );
            assert_eq!(st(t).phi, want, "φ at {t}");
            assert_eq!(
                st(t).phi_dot.fixed_rows::<3>(0),
                v,
                "φ̇'s velocity part at {t}"
            );
        }
        // x(t) = 1 + 0.8t + 3 sin(0.2t + 0.3) at t = 2 by hand
        let (x, vx, ax) = path.x.eval(2.0);
        let (s, c) = 0.7f64.sin_cos();
        assert!((x - (2.6 + 3.0 * s)).abs() < 1e-14);
        assert!((vx - (0.8 + 0.6 * c)).abs() < 1e-15);
        assert!((ax + 0.12 * s).abs() < 1e-15);
    }

    /// Table 2 at t = 0 and t = 280 s (y at its crest, 280 sin(π/2)):
    /// (a, b, c) = (0, 0, 11), (0, 14√3, −31), (21, −7√3, −31), (−21, −7√3, −31).
    #[test]
    fn paper_leaders_are_table_2() {
        let r3 = 3f64.sqrt();
        let offsets = [
            (0.0, 0.0, 11.0),
            (0.0, 14.0 * r3, -31.0),
            (21.0, -7.0 * r3, -31.0),
            (-21.0, -7.0 * r3, -31.0),
        ];
        for (path, (a, b, c)) in SinePath::paper_leaders().iter().zip(offsets) {
            assert!((path.sample(0.0).p - Vec3::new(a, b, c)).abs().max() < 1e-12);
            let at = path.sample(280.0);
            let want = Vec3::new(0.6 * 280.0 + a, 280.0 + b, -0.25 * 280.0 + c);
            assert!((at.p - want).abs().max() < 1e-9, "{} vs {want}", at.p);
            assert!(
                (at.v - Vec3::new(0.6, 0.0, -0.25)).abs().max() < 1e-12,
                "{}",
                at.v
            );
        }
    }

    #[test]
    fn paper_leader_attitude_at_start() {
        let st = leader_state(&SinePath::paper_leaders()[0].sample(0.0), 0.0, None).unwrap();
        let vy = 280.0 * std::f64::consts::PI / 560.0;
        assert!((st.phi[4] - vy.atan2(0.6)).abs() < 1e-15);
        assert!((st.phi[3] - (-0.25 / (0.36 + vy * vy).sqrt()).atan()).abs() < 1e-15);
        assert_eq!(st.phi[2], 11.0);
    }

    #[test]
    fn heading_is_unwrapped_through_180_degrees() {
        // A circle of radius 10 at 1 rad/s: ψ must grow without jumps.
        let path = SinePath {
            x: SineAxis {
                amplitude: 10.0,
                omega: 1.0,
                phase: std::f64::consts::FRAC_PI_2,
                ..Default::default()
            },
            y: SineAxis {
                amplitude: 10.0,
                omega: 1.0,
                ..Default::default()
            },
            z: SineAxis::default(),
        };
        let mut leader = Leader::new(std::sync::Arc::new(path));
        let mut prev = leader.state(0.0).unwrap().phi[4];
        for i in 1..2000 {
            let psi = leader.state(i as f64 * 0.01).unwrap().phi[4];
            assert!((psi - prev - 0.01).abs() < 1e-9, "ψ jumped at step {i}");
            prev = psi;
        }
        assert!(prev > 19.0);
    }

    #[test]
    fn vertical_leader_is_an_error() {
        let s = PathSample {
            p: Vec3::zeros(),
            v: Vec3::new(0.0, 0.0, 1.0),
            a: Vec3::zeros(),
        };
        assert!(matches!(
            leader_state(&s, 3.0, None),
            Err(CoreError::VerticalLeader { t }) if t == 3.0
        ));
    }
}
