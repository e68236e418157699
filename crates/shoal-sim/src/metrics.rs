//! Streaming metrics of a run, updated at *every* step (not only recorded ones), and the claims
//! table that compares them with what a scenario expects (for the paper: SPEC §6).

use crate::fleet::FollowerSample;
use crate::scenario::{channel_index, Validated};
use serde::Serialize;
use shoal_core::Vec5;

/// Per-follower metrics.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FollowerMetrics {
    /// Follower name.
    pub name: String,
    /// ‖E_c(0)‖.
    pub ec0: f64,
    /// max ‖E_c‖ over t ≥ `containment_after`.
    pub max_ec_after: f64,
    /// max ‖E_e‖ over t ≥ `estimation_after`.
    pub max_ee_after: f64,
    /// Time from which ‖E_c‖ < settle_tolerance until the end; `None` if it ends above.
    pub settle_time: Option<f64>,
    /// ‖E_c‖ at the last step.
    pub final_ec: f64,
    /// ∫‖E_c‖ dt (IAE).
    pub iae_ec: f64,
    /// ∫‖τ‖ dt, the control effort (applied input).
    pub effort: f64,
    /// max |τ_i| over the run and all channels.
    pub max_abs_tau: f64,
    /// max |τ_i| over t ≥ `containment_after`.
    pub max_abs_tau_after: f64,
    /// Saturated channel-samples over t ≥ `saturation_free_after`.
    pub saturated_after: u64,
    /// Whether every |τ_i| ≤ τ_max,i at every step.
    pub within_bounds: bool,
    /// Distance to the leaders' convex hull at the last recorded step (m).
    pub final_hull_distance: f64,
    /// max distance to the hull over recorded steps with t ≥ `containment_after` (m).
    pub max_hull_distance_after: f64,
}

/// Saturated share of input channel-samples over one window.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SaturationWindow {
    /// Start (s).
    pub from: f64,
    /// End (s).
    pub to: f64,
    /// Saturated channel-samples.
    pub saturated: u64,
    /// All channel-samples.
    pub total: u64,
    /// saturated / total.
    pub share: f64,
}

/// All metrics of a run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunMetrics {
    /// The times the metrics refer to.
    pub containment_after: f64,
    /// See [`FollowerMetrics::max_ee_after`].
    pub estimation_after: f64,
    /// See [`FollowerMetrics::saturated_after`].
    pub saturation_free_after: f64,
    /// See [`FollowerMetrics::settle_time`].
    pub settle_tolerance: f64,
    /// Per follower.
    pub followers: Vec<FollowerMetrics>,
    /// Fleet-wide saturated shares.
    pub saturation: Vec<SaturationWindow>,
    /// Saturated share of all input channel-samples of the run.
    pub saturated_share: f64,
    /// max |ω3 − Q| in the observer claim's channel and follower over t ≥ after.
    pub observer_max_error: Option<f64>,
    /// Simulated time at the last step.
    pub t_end: f64,
    /// Steps taken (including t = 0).
    pub steps: u64,
}

impl RunMetrics {
    /// Time from which every follower's ‖E_c‖ stays below the settle tolerance; `None` if one
    /// never settles.
    pub fn fleet_settle_time(&self) -> Option<f64> {
        self.followers
            .iter()
            .map(|f| f.settle_time)
            .try_fold(0.0f64, |a, s| s.map(|s| a.max(s)))
    }

    /// The largest per-follower value of `field`.
    pub fn fleet_max(&self, field: impl Fn(&FollowerMetrics) -> f64) -> f64 {
        self.followers.iter().map(field).fold(0.0, f64::max)
    }

    /// The sum over followers of `field`.
    pub fn fleet_sum(&self, field: impl Fn(&FollowerMetrics) -> f64) -> f64 {
        self.followers.iter().map(field).sum()
    }
}

/// Accumulates [`RunMetrics`] step by step in O(N) memory.
#[derive(Debug, Clone)]
pub struct MetricsAccumulator {
    m: RunMetrics,
    dt: f64,
    tau_max: shoal_core::Vec5,
    window_starts: Vec<f64>,
    observer: Option<(usize, usize, f64)>,
    last_above: Vec<Option<f64>>,
    /// (saturated, all) channel-samples of the whole run.
    saturated_all: (u64, u64),
}

/// ‖v‖: the sum of squares from 0 in index order, as nalgebra's `norm` of a 5-vector adds
/// them, without its generic code.
#[inline]
fn norm(v: &Vec5) -> f64 {
    v.iter().fold(0.0, |sum, x| sum + x * x).sqrt()
}

impl MetricsAccumulator {
    /// For a validated scenario. Times default to 40 s (containment, saturation) and 6 s
    /// (estimation), the paper's, when the scenario's `[claims]` does not set them.
    pub fn new(v: &Validated) -> Self {
        let cl = &v.scenario.claims;
        let names = v.topology.follower_names();
        let observer = cl.observer.as_ref().map(|o| {
            (
                names.iter().position(|n| n == &o.follower).unwrap_or(0),
                channel_index(&o.channel).unwrap_or(0),
                o.after,
            )
        });
        let horizon = v.scenario.simulation.horizon;
        let starts = cl.saturation_windows.clone();
        let saturation = starts
            .iter()
            .enumerate()
            .map(|(i, &from)| SaturationWindow {
                from,
                to: starts.get(i + 1).copied().unwrap_or(horizon),
                saturated: 0,
                total: 0,
                share: 0.0,
            })
            .collect();
        MetricsAccumulator {
            m: RunMetrics {
                containment_after: cl.containment_time(),
                estimation_after: cl.estimation_time(),
                saturation_free_after: cl.saturation_free_time(),
                settle_tolerance: cl.settle_tolerance,
                followers: names
                    .iter()
                    .map(|n| FollowerMetrics {
                        name: n.clone(),
                        ec0: f64::NAN,
                        max_ec_after: 0.0,
                        max_ee_after: 0.0,
                        settle_time: None,
                        final_ec: f64::NAN,
                        iae_ec: 0.0,
                        effort: 0.0,
                        max_abs_tau: 0.0,
                        max_abs_tau_after: 0.0,
                        saturated_after: 0,
                        within_bounds: true,
                        final_hull_distance: f64::NAN,
                        max_hull_distance_after: 0.0,
                    })
                    .collect(),
                saturation,
                saturated_share: 0.0,
                observer_max_error: observer.map(|_| 0.0),
                t_end: 0.0,
                steps: 0,
            },
            dt: v.scenario.simulation.dt,
            tau_max: v.gains.tau_max,
            window_starts: starts,
            observer,
            last_above: vec![None; names.len()],
            saturated_all: (0, 0),
        }
    }

    /// Folds in one step's samples at time t.
    ///
    /// Runs at every step of a run on the stepping thread (8 % of its instructions with
    /// nalgebra's generic norms and maps; the loops below compute the same numbers in the same
    /// order, so the metrics are unchanged bit for bit, and test
    /// `norm_matches_nalgebra_bit_for_bit` holds them to that).
    pub fn update(&mut self, t: f64, samples: &[FollowerSample]) {
        let m = &mut self.m;
        let first = m.steps == 0;
        // the window containing t: the last start ≤ t
        let window = self.window_starts.iter().rposition(|&s| s <= t);
        let containment = t >= m.containment_after;
        let estimation = t >= m.estimation_after;
        let saturation_counted = t >= m.saturation_free_after;
        let mut n_sat_all = 0u64;
        for ((s, fm), last_above) in samples
            .iter()
            .zip(&mut m.followers)
            .zip(&mut self.last_above)
        {
            let ec = norm(&s.ec);
            if first {
                fm.ec0 = ec;
            }
            fm.final_ec = ec;
            fm.iae_ec += ec * self.dt;
            let tau = &s.vehicle.tau_applied;
            fm.effort += norm(tau) * self.dt;
            if containment {
                fm.max_ec_after = fm.max_ec_after.max(ec);
            }
            if estimation {
                fm.max_ee_after = fm.max_ee_after.max(norm(&s.ee));
            }
            if ec >= m.settle_tolerance {
                *last_above = Some(t);
            }
            let mut tau_abs = 0.0f64;
            let mut beyond = false;
            for (x, bound) in tau.iter().zip(self.tau_max.iter()) {
                tau_abs = tau_abs.max(x.abs());
                beyond |= x.abs() > *bound;
            }
            fm.max_abs_tau = fm.max_abs_tau.max(tau_abs);
            if containment {
                fm.max_abs_tau_after = fm.max_abs_tau_after.max(tau_abs);
            }
            if beyond {
                fm.within_bounds = false;
            }
            let n_sat = s
                .vehicle
                .saturated
                .iter()
                .map(|&b| u64::from(b))
                .sum::<u64>();
            if saturation_counted {
                fm.saturated_after += n_sat;
            }
            n_sat_all += n_sat;
        }
        let channels = 5 * samples.len() as u64;
        self.saturated_all.0 += n_sat_all;
        self.saturated_all.1 += channels;
        if let Some(w) = window {
            m.saturation[w].saturated += n_sat_all;
            m.saturation[w].total += channels;
        }
        if let Some((k, ch, after)) = self.observer {
            if t >= after {
                let err = (samples[k].vehicle.qhat[ch] - samples[k].vehicle.q_true[ch]).abs();
                let e = m.observer_max_error.get_or_insert(0.0);
                *e = e.max(err);
            }
        }
        m.t_end = t;
        m.steps += 1;
    }

    /// The follower whose true composite disturbance Q the observer claim reads at time t,
    /// if any (the others' Q is only recorded).
    pub fn observed_follower(&self, t: f64) -> Option<usize> {
        self.observer
            .and_then(|(k, _, after)| (t >= after).then_some(k))
    }

    /// An empty tracker of the hull distances of the recorded steps, with this run's
    /// containment time (it can be fed on another thread than this accumulator).
    pub fn hull_stats(&self) -> HullStats {
        let n = self.m.followers.len();
        HullStats {
            containment_after: self.m.containment_after,
            last: vec![f64::NAN; n],
            max_after: vec![0.0; n],
        }
    }

    /// The final metrics, with the hull distances tracked over the recorded steps.
    pub fn finish(mut self, hull: &HullStats) -> RunMetrics {
        for (k, fm) in self.m.followers.iter_mut().enumerate() {
            fm.final_hull_distance = hull.last.get(k).copied().unwrap_or(f64::NAN);
            fm.max_hull_distance_after = hull.max_after.get(k).copied().unwrap_or(0.0);
            fm.settle_time = match self.last_above[k] {
                None => Some(0.0),
                Some(t) if t >= self.m.t_end => None,
                Some(t) => Some(((t + self.dt) * 1e9).round() / 1e9),
            };
        }
        let (sat, total) = self.saturated_all;
        self.m.saturated_share = if total > 0 {
            sat as f64 / total as f64
        } else {
            0.0
        };
        for w in &mut self.m.saturation {
            w.share = if w.total > 0 {
                w.saturated as f64 / w.total as f64
            } else {
                0.0
            };
        }
        self.m
    }
}

/// Each follower's distance to the leaders' convex hull over the recorded steps (a hull query
/// costs far more than a control step, so it runs at the recording rate only): the last one
/// and the largest from the containment time on.
#[derive(Debug, Clone, PartialEq)]
pub struct HullStats {
    containment_after: f64,
    last: Vec<f64>,
    max_after: Vec<f64>,
}

impl HullStats {
    /// Folds in one recorded step's distances (one per follower, in scenario order).
    pub fn update(&mut self, t: f64, distances: &[f64]) {
        let after = t >= self.containment_after;
        for ((last, max), &d) in self.last.iter_mut().zip(&mut self.max_after).zip(distances) {
            *last = d;
            if after {
                *max = max.max(d);
            }
        }
    }
}

/// One row of the claims table.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ClaimRow {
    /// What is measured.
    pub quantity: String,
    /// What the scenario (for the paper: the paper or the authors' logs) says.
    pub expected: String,
    /// What this run measured.
    pub measured: String,
    /// Pass/fail; `None` for information rows.
    pub pass: Option<bool>,
}

/// The claims table of a finished run.
pub fn claims_table(v: &Validated, m: &RunMetrics) -> Vec<ClaimRow> {
    let cl = &v.scenario.claims;
    let mut rows = Vec::new();
    let mut row = |quantity: String, expected: String, measured: String, pass: Option<bool>| {
        rows.push(ClaimRow {
            quantity,
            expected,
            measured,
            pass,
        })
    };
    for fm in &m.followers {
        if let Some(&e) = cl.ec0.get(&fm.name) {
            row(
                format!("‖E_c(0)‖ {}", fm.name),
                format!("{e} ± {:e}", cl.ec0_tolerance),
                format!("{:.6}", fm.ec0),
                Some((fm.ec0 - e).abs() <= cl.ec0_tolerance),
            );
        }
    }
    if let Some(bound) = cl.containment_bound {
        for fm in &m.followers {
            row(
                format!("max ‖E_c‖ {}, t ≥ {} s", fm.name, m.containment_after),
                format!("< {bound}"),
                format!("{:.5}", fm.max_ec_after),
                Some(fm.max_ec_after < bound),
            );
        }
    }
    if let Some(bound) = cl.containment_bound {
        let worst = m.followers.iter().max_by(|a, b| {
            a.max_hull_distance_after
                .total_cmp(&b.max_hull_distance_after)
        });
        if let Some(w) = worst {
            row(
                format!(
                    "max distance to the leaders' hull, t ≥ {} s",
                    m.containment_after
                ),
                format!("< {bound} m (inside)"),
                format!("{:.2e} m ({})", w.max_hull_distance_after, w.name),
                Some(w.max_hull_distance_after < bound),
            );
        }
    }
    if let Some(bound) = cl.estimation_bound {
        for fm in &m.followers {
            row(
                format!("max ‖E_e‖ {}, t ≥ {} s", fm.name, m.estimation_after),
                format!("≤ {bound}"),
                format!("{:.5}", fm.max_ee_after),
                Some(fm.max_ee_after <= bound),
            );
        }
    }
    let max_tau = m.fleet_max(|f| f.max_abs_tau);
    row(
        "max |τ|, all followers, whole run".into(),
        format!("≤ τ_max ({})", fmt_vec(&v.gains.tau_max)),
        format!("{max_tau:.2}"),
        Some(m.followers.iter().all(|f| f.within_bounds)),
    );
    if cl.saturation_free_after.is_some() {
        let n: u64 = m.followers.iter().map(|f| f.saturated_after).sum();
        row(
            format!("saturated input samples, t ≥ {} s", m.saturation_free_after),
            "0".into(),
            n.to_string(),
            Some(n == 0),
        );
    }
    if let (Some(o), Some(err)) = (&cl.observer, m.observer_max_error) {
        row(
            format!(
                "max |ω3,{} − Q_{}| {}, t ≥ {} s",
                o.channel, o.channel, o.follower, o.after
            ),
            format!("< {}", o.bound),
            format!("{err:.5}"),
            Some(err < o.bound),
        );
    }
    // information rows
    for (i, w) in m.saturation.iter().enumerate() {
        let reference = cl
            .saturation_share_reference
            .as_ref()
            .map(|r| format!("{:.0} % (reference)", r[i] * 100.0))
            .unwrap_or_else(|| "—".into());
        row(
            format!("saturated share {}–{} s", w.from, w.to),
            reference,
            format!("{:.1} %", w.share * 100.0),
            None,
        );
    }
    let max_after = m.fleet_max(|f| f.max_abs_tau_after);
    row(
        format!("max |τ|, t ≥ {} s", m.containment_after),
        "—".into(),
        format!("{max_after:.1}"),
        None,
    );
    let settle = m.fleet_settle_time();
    row(
        format!("all ‖E_c‖ < {} from", m.settle_tolerance),
        "—".into(),
        settle.map_or("never".into(), |s| format!("{s:.2} s")),
        None,
    );
    rows
}

fn fmt_vec(v: &shoal_core::Vec5) -> String {
    if v.iter().all(|&x| x == v[0]) {
        format!("{}", v[0])
    } else {
        format!("{:?}", v.as_slice())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn norm_matches_nalgebra_bit_for_bit() {
        // magnitudes from 1e-100 to 1e100 and both signs, so that rounding and the order of
        // the additions show
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let mut next = || rng.gen_range(-0.5..0.5) * 10f64.powi(rng.gen_range(-100..=100));
        for _ in 0..100_000 {
            let v = Vec5::new(next(), next(), next(), next(), next());
            assert_eq!(norm(&v).to_bits(), v.norm().to_bits(), "{v:?}");
        }
        assert_eq!(norm(&Vec5::zeros()).to_bits(), 0.0f64.to_bits());
        assert!(norm(&Vec5::new(f64::NAN, 0.0, 0.0, 0.0, 0.0)).is_nan());
    }
}
