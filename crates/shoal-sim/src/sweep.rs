//! `shoal sweep`: a Monte Carlo study over seeds, parallel, deterministic per seed whatever the
//! thread count, and shardable across machines (`--shard I/N`, then `merge`).
//!
//! Each run draws, from a ChaCha8 generator seeded with its seed: an offset of every follower's
//! initial position (uniform in ±`initial_offset` m per axis), a factor on the disturbance
//! (uniform in `disturbance_scale`) and a factor on the true plants' masses (uniform in
//! `mass_scale`, model mismatch; the controllers keep their nominal model).

use crate::leaders::SharedTimeInputs;
use crate::model::Model;
use crate::outcome::{csv_text, RunOutcome};
use crate::scenario::{Scenario, ScenarioError, SweepSpec};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use shoal_core::disturbance::{DisturbanceModel, ScaledDisturbance};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;

/// One run of a sweep: its seed, what was drawn and what it measured.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepRow {
    /// Seed.
    pub seed: u64,
    /// Largest |offset| drawn over all followers and axes (m).
    pub max_initial_offset: f64,
    /// Disturbance factor drawn.
    pub disturbance_scale: f64,
    /// Mass factor drawn.
    pub mass_scale: f64,
    /// Loss probability drawn (empty if the sweep draws none).
    pub loss: Option<f64>,
    /// Latency drawn (s; empty if the sweep draws none).
    pub latency: Option<f64>,
    /// Settling time (s), empty if never.
    pub settle_time: Option<f64>,
    /// max over followers of max ‖E_c‖ over t ≥ max_ec_after.
    pub max_ec_after: f64,
    /// Saturated share of all input samples.
    pub saturated_share: f64,
    /// Whether the run failed.
    pub diverged: bool,
    /// The vehicle whose step failed, if the run failed.
    pub failed_vehicle: Option<String>,
    /// Simulated time of the failure (s).
    pub failed_at: Option<f64>,
    /// What failed ([`shoal_core::CoreError::kind`], e.g. `singular_pitch`; `io` if the run
    /// could not write).
    pub failure: Option<String>,
}

/// Which slice of the seeds to run: shard `index` (1-based) of `count`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// 1 … count.
    pub index: u64,
    /// Number of shards.
    pub count: u64,
}

impl Shard {
    /// The whole sweep.
    pub const ALL: Shard = Shard { index: 1, count: 1 };

    /// Parses `I/N` with 1 ≤ I ≤ N.
    pub fn parse(s: &str) -> Result<Shard, BadShard> {
        let bad = |why: String| BadShard {
            text: s.to_string(),
            why,
        };
        let (i, n) = s
            .split_once('/')
            .ok_or_else(|| bad("expected I/N, e.g. 3/8".into()))?;
        let number = |x: &str| {
            x.trim()
                .parse::<u64>()
                .map_err(|_| bad(format!("{x:?} is not a number")))
        };
        let (i, n) = (number(i)?, number(n)?);
        if n == 0 || i == 0 || i > n {
            return Err(bad("need 1 ≤ I ≤ N".into()));
        }
        Ok(Shard { index: i, count: n })
    }

    /// Whether the `k`-th run (0-based) belongs to this shard.
    pub fn owns(&self, k: u64) -> bool {
        k % self.count == self.index - 1
    }
}

/// A shard that is not `I/N` with 1 ≤ I ≤ N.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("--shard {text:?}: {why}")]
pub struct BadShard {
    /// What was given.
    pub text: String,
    /// What is wrong with it.
    pub why: String,
}

/// A `sweep.csv` that cannot be read back.
#[derive(Debug, thiserror::Error)]
pub enum SweepCsvError {
    /// Not a sweep.csv of this version (the columns differ).
    #[error("not a sweep.csv of this version (columns {found:?}, expected {expected:?})")]
    Columns {
        /// The header found.
        found: Vec<String>,
        /// The header expected.
        expected: Vec<String>,
    },
    /// A line that does not parse.
    #[error("line {line}: {source}")]
    Line {
        /// 1-based line number.
        line: usize,
        /// What the CSV reader said.
        #[source]
        source: csv::Error,
    },
    /// Not CSV at all.
    #[error("not a sweep.csv ({0})")]
    Csv(#[from] csv::Error),
}

/// Errors of a sweep.
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    /// No `[sweep]` section.
    #[error("the scenario has no [sweep] section (see docs/scenario.md)")]
    NoSweep,
    /// A bad `[sweep]` value or a scenario error.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// Shards that do not belong together.
    #[error("cannot merge: {0}")]
    Merge(String),
}

/// The scenario's `[sweep]`, checked, with the scenario itself.
pub fn validate_spec(s: &Scenario) -> Result<SweepSpec, SweepError> {
    let spec = s.sweep.clone().ok_or(SweepError::NoSweep)?;
    spec.check()?;
    s.validate()?;
    Ok(spec)
}

fn draw(rng: &mut ChaCha8Rng, r: [f64; 2]) -> f64 {
    if r[0] == r[1] {
        r[0]
    } else {
        rng.gen_range(r[0]..r[1])
    }
}

/// What one seed of a sweep drew.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SeedDraws {
    /// Largest |offset| drawn over all followers and axes (m).
    pub max_initial_offset: f64,
    /// Factor on the disturbance.
    pub disturbance_scale: f64,
    /// Factor on the true plants' masses.
    pub mass_scale: f64,
    /// Loss probability of every link, if the sweep draws it.
    pub loss: Option<f64>,
    /// Latency of every link (s), if the sweep draws it.
    pub latency: Option<f64>,
}

/// The scenario of run `seed` of a sweep (its start positions shifted, its containment time
/// the sweep's), its model with the drawn disturbance and mass factors applied, and the draws:
/// what [`run_one`] runs, and what `shoal run FILE --sweep-seed K` runs with every output.
pub fn seed_scenario(
    s: &Scenario,
    spec: &SweepSpec,
    seed: u64,
) -> Result<(Scenario, Model, SeedDraws), ScenarioError> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut scenario = s.clone();
    let mut max_offset: f64 = 0.0;
    for f in &mut scenario.followers {
        for axis in 0..3 {
            let o = if spec.initial_offset > 0.0 {
                rng.gen_range(-spec.initial_offset..spec.initial_offset)
            } else {
                0.0
            };
            f.eta0[axis] += o;
            max_offset = max_offset.max(o.abs());
        }
    }
    let d_scale = draw(&mut rng, spec.disturbance_scale);
    let m_scale = draw(&mut rng, spec.mass_scale);
    // the network's draws come after the others: a sweep without them draws as before
    let loss = spec.loss.map(|r| draw(&mut rng, r));
    let latency = spec.latency.map(|r| draw(&mut rng, r));
    if loss.is_some() || latency.is_some() {
        let c = scenario.communication.get_or_insert_with(Default::default);
        c.seed = seed;
        if let Some(p) = loss {
            c.loss = crate::scenario::LossSpec::Bernoulli { p };
        }
        if let Some(l) = latency {
            c.delay.latency = Some(l);
        }
    }
    scenario.claims.containment_after =
        Some(spec.max_ec_after.unwrap_or(s.claims.containment_time()));
    let mut v = scenario.validate()?;
    // one scaled model per model of the scenario, so that followers sharing a model still share
    // it (and its time part, computed once per step)
    let (models, index) = crate::model::distinct_models(v.followers.iter().map(|f| &f.disturbance));
    let scaled: Vec<Arc<dyn DisturbanceModel>> = models
        .into_iter()
        .map(|inner| {
            Arc::new(ScaledDisturbance {
                factor: d_scale,
                inner,
            }) as Arc<dyn DisturbanceModel>
        })
        .collect();
    for (f, &k) in v.followers.iter_mut().zip(&index) {
        f.disturbance = scaled[k].clone();
        f.truth.mass *= m_scale;
    }
    let draws = SeedDraws {
        max_initial_offset: max_offset,
        disturbance_scale: d_scale,
        mass_scale: m_scale,
        loss,
        latency,
    };
    Ok((scenario, v, draws))
}

/// One run of the sweep.
pub fn run_one(s: &Scenario, spec: &SweepSpec, seed: u64) -> Result<SweepRow, ScenarioError> {
    run_one_sharing(s, spec, seed, None)
}

/// [`run_one`], reading the leaders' states and the disturbances' time parts from `shared`
/// ([`shared_time_inputs`]) when it fits: the same row bit for bit.
pub fn run_one_sharing(
    s: &Scenario,
    spec: &SweepSpec,
    seed: u64,
    shared: Option<&Arc<SharedTimeInputs>>,
) -> Result<SweepRow, ScenarioError> {
    let (_, v, draws) = seed_scenario(s, spec, seed)?;
    let sink = &mut crate::recorder::NullSink;
    let result = crate::run::run_sharing(&v, sink, &mut |_, _| {}, shared);
    Ok(SweepRow::new(seed, &draws, &RunOutcome::of(&result)))
}

/// Most bytes the leaders' states and time parts shared by a sweep's runs may take: 256 MiB,
/// 730 000 steps of the paper's four leaders (a 100 s paper sweep needs 37 MB). A longer run
/// computes the steps after them itself.
pub const SHARED_TIME_INPUTS_BYTES: usize = 256 << 20;

/// The leaders' states and the disturbances' time parts every run of the sweep steps through,
/// computed once (at most [`SHARED_TIME_INPUTS_BYTES`]), from the model of `seed`: the runs'
/// draws change their followers only.
pub fn shared_time_inputs(
    s: &Scenario,
    spec: &SweepSpec,
    seed: u64,
) -> Result<Option<SharedTimeInputs>, ScenarioError> {
    let (_, v, _) = seed_scenario(s, spec, seed)?;
    let fleet = crate::fleet::Fleet::new(&v);
    Ok(fleet.shared_time_inputs(v.simulation.steps, SHARED_TIME_INPUTS_BYTES))
}

impl SweepRow {
    /// The row of seed `seed`: what it drew and what came of it.
    pub fn new(seed: u64, draws: &SeedDraws, outcome: &RunOutcome) -> Self {
        let failure = outcome.failure.as_ref();
        SweepRow {
            seed,
            max_initial_offset: draws.max_initial_offset,
            disturbance_scale: draws.disturbance_scale,
            mass_scale: draws.mass_scale,
            loss: draws.loss,
            latency: draws.latency,
            settle_time: outcome.settle_time,
            max_ec_after: outcome.max_ec_after,
            saturated_share: outcome.saturated_share,
            diverged: outcome.failed(),
            failed_vehicle: failure.and_then(|f| f.vehicle.clone()),
            failed_at: failure.and_then(|f| f.t),
            failure: failure.map(|f| f.kind.clone()),
        }
    }
}

/// Runs this shard's seeds in parallel; rows sorted by seed. `progress(done, total)` is called
/// from worker threads.
pub fn run_sweep(
    s: &Scenario,
    shard: Shard,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Vec<SweepRow>, SweepError> {
    let spec = validate_spec(s)?;
    run_seeds(s, &spec, &shard_seeds(&spec, shard), &|| false, progress)
}

/// The seeds of `shard`, in order.
pub fn shard_seeds(spec: &SweepSpec, shard: Shard) -> Vec<u64> {
    (0..spec.runs)
        .filter(|&k| shard.owns(k))
        .map(|k| spec.first_seed + k)
        .collect()
}

/// Runs `seeds` in parallel, rows sorted by seed; a seed not yet started when `stop()` turns
/// true is skipped (the runs under way finish), so an interrupted sweep returns exactly the
/// rows it completed. `progress(done, total)` is called from worker threads.
pub fn run_seeds(
    s: &Scenario,
    spec: &SweepSpec,
    seeds: &[u64],
    stop: &(dyn Fn() -> bool + Sync),
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Vec<SweepRow>, SweepError> {
    let done = AtomicUsize::new(0);
    let total = seeds.len();
    // computed once for all the runs (a single run computes its own)
    let shared = match seeds {
        [first, _, ..] => shared_time_inputs(s, spec, *first)?.map(Arc::new),
        _ => None,
    };
    let rows = seeds
        .par_iter()
        .filter_map(|&seed| {
            if stop() {
                return None;
            }
            let r = run_one_sharing(s, spec, seed, shared.as_ref());
            progress(done.fetch_add(1, Ordering::Relaxed) + 1, total);
            Some(r)
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(rows)
}

/// CSV text of rows, one per run, columns in [`SweepRow`]'s field order.
pub fn rows_to_csv(rows: &[SweepRow]) -> Result<String, csv::Error> {
    csv_text(rows, &CSV_COLUMNS)
}

/// The columns of sweep.csv, in file order.
pub const CSV_COLUMNS: [&str; 13] = [
    "seed",
    "max_initial_offset",
    "disturbance_scale",
    "mass_scale",
    "loss",
    "latency",
    "settle_time",
    "max_ec_after",
    "saturated_share",
    "diverged",
    "failed_vehicle",
    "failed_at",
    "failure",
];

/// Parses what [`rows_to_csv`] wrote; an error names the line.
pub fn rows_from_csv(text: &str) -> Result<Vec<SweepRow>, SweepCsvError> {
    let mut r = csv::Reader::from_reader(text.as_bytes());
    let header = r.headers()?.clone();
    if header.iter().ne(CSV_COLUMNS) {
        return Err(SweepCsvError::Columns {
            found: header.iter().map(String::from).collect(),
            expected: CSV_COLUMNS.iter().map(|c| c.to_string()).collect(),
        });
    }
    r.deserialize()
        .enumerate()
        .map(|(i, row)| {
            row.map_err(|source| SweepCsvError::Line {
                line: i + 2,
                source,
            })
        })
        .collect()
}

/// Quantiles of one metric.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Quantiles {
    /// Runs with a value.
    pub n: usize,
    /// 5th percentile.
    pub p05: f64,
    /// Median.
    pub p50: f64,
    /// 95th percentile.
    pub p95: f64,
    /// Maximum.
    pub max: f64,
}

fn quantiles(mut v: Vec<f64>) -> Option<Quantiles> {
    v.retain(|x| x.is_finite());
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let q = |p: f64| v[((p * (v.len() - 1) as f64).round() as usize).min(v.len() - 1)];
    Some(Quantiles {
        n: v.len(),
        p05: q(0.05),
        p50: q(0.5),
        p95: q(0.95),
        max: v[v.len() - 1],
    })
}

/// The summary of a (merged) sweep.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepSummary {
    /// Scenario name.
    pub scenario: String,
    /// The `[sweep]` section.
    pub spec: SweepSpec,
    /// Which shard these rows are (1/1 for a whole or merged sweep).
    pub shard: Shard,
    /// Rows.
    pub runs: usize,
    /// Runs that diverged.
    pub diverged: usize,
    /// Runs that never settled (including diverged).
    pub never_settled: usize,
    /// Failed runs per kind of failure (the `failure` column), e.g. `singular_pitch: 53`.
    #[serde(default)]
    pub failures: std::collections::BTreeMap<String, usize>,
    /// When the failed runs failed (s).
    #[serde(default)]
    pub failed_at: Option<Quantiles>,
    /// Settling time quantiles over the runs that settled.
    pub settle_time: Option<Quantiles>,
    /// max ‖E_c‖ quantiles.
    pub max_ec_after: Option<Quantiles>,
    /// Saturated-share quantiles.
    pub saturated_share: Option<Quantiles>,
}

/// Summarises rows.
pub fn summarise(
    scenario: &str,
    spec: &SweepSpec,
    shard: Shard,
    rows: &[SweepRow],
) -> SweepSummary {
    SweepSummary {
        scenario: scenario.to_string(),
        spec: spec.clone(),
        shard,
        runs: rows.len(),
        diverged: rows.iter().filter(|r| r.diverged).count(),
        never_settled: rows.iter().filter(|r| r.settle_time.is_none()).count(),
        failures: rows.iter().filter_map(|r| r.failure.clone()).fold(
            Default::default(),
            |mut counts, kind| {
                *counts.entry(kind).or_insert(0) += 1;
                counts
            },
        ),
        failed_at: quantiles(rows.iter().filter_map(|r| r.failed_at).collect()),
        settle_time: quantiles(rows.iter().filter_map(|r| r.settle_time).collect()),
        max_ec_after: quantiles(rows.iter().map(|r| r.max_ec_after).collect()),
        saturated_share: quantiles(rows.iter().map(|r| r.saturated_share).collect()),
    }
}

/// Merges shards: checks they are the shards 1…N of the same sweep, each once, and that every
/// seed appears exactly once; returns the rows sorted by seed and the summary of the whole.
pub fn merge(
    parts: &[(SweepSummary, Vec<SweepRow>)],
) -> Result<(SweepSummary, Vec<SweepRow>), SweepError> {
    let bad = |m: String| SweepError::Merge(m);
    let (first, _) = parts.first().ok_or_else(|| bad("no shards given".into()))?;
    let count = first.shard.count;
    let mut seen_shards = vec![false; count as usize];
    for (s, _) in parts {
        if s.scenario != first.scenario || s.spec != first.spec {
            return Err(bad(format!(
                "shard {}/{} is of another sweep ({:?})",
                s.shard.index, s.shard.count, s.scenario
            )));
        }
        if s.shard.count != count {
            return Err(bad(format!(
                "shard {}/{} is not of {count} shards",
                s.shard.index, s.shard.count
            )));
        }
        let slot = &mut seen_shards[(s.shard.index - 1) as usize];
        if *slot {
            return Err(bad(format!("shard {}/{count} given twice", s.shard.index)));
        }
        *slot = true;
    }
    if let Some(missing) = seen_shards.iter().position(|&s| !s) {
        return Err(bad(format!("shard {}/{count} is missing", missing + 1)));
    }
    let mut rows: Vec<SweepRow> = parts.iter().flat_map(|(_, r)| r.iter().cloned()).collect();
    rows.sort_by_key(|r| r.seed);
    let expected: Vec<u64> = (0..first.spec.runs)
        .map(|k| first.spec.first_seed + k)
        .collect();
    let got: Vec<u64> = rows.iter().map(|r| r.seed).collect();
    if got != expected {
        return Err(bad(format!(
            "the shards hold {} runs, the sweep has {} (seeds {}…): a shard is incomplete or repeated",
            got.len(),
            expected.len(),
            first.spec.first_seed
        )));
    }
    let summary = summarise(&first.scenario, &first.spec, Shard::ALL, &rows);
    Ok((summary, rows))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn small() -> Scenario {
        let mut s = Scenario::paper();
        s.simulation.horizon = 8.0;
        s.sweep = Some(SweepSpec {
            runs: 7,
            first_seed: 100,
            initial_offset: 2.0,
            disturbance_scale: [0.5, 3.0],
            mass_scale: [0.9, 1.3],
            max_ec_after: Some(5.0),
            loss: None,
            latency: None,
        });
        s
    }

    /// [`small`] drawing the network's loss and latency too.
    fn small_with_network() -> Scenario {
        let mut s = small();
        let spec = s.sweep.as_mut().unwrap();
        spec.loss = Some([0.0, 0.6]);
        spec.latency = Some([0.0, 0.3]);
        s
    }

    #[test]
    fn seeding_scales_each_model_once_so_followers_sharing_one_still_do() {
        // F1…F4 share the scenario's model, F5 has its own: after seeding, one scaled model for
        // the four and another for F5, each wrapping the model it replaced
        let mut s = small();
        s.followers[4].disturbance = Some(crate::scenario::DisturbanceSpec::Paper { scale: 2.0 });
        let spec = s.sweep.clone().unwrap();
        let (_, v, draws) = seed_scenario(&s, &spec, 101).unwrap();
        let d: Vec<_> = v.followers.iter().map(|f| f.disturbance.clone()).collect();
        for k in 1..4 {
            assert!(
                Arc::ptr_eq(&d[0], &d[k]),
                "F{} has a model of its own",
                k + 1
            );
        }
        assert!(!Arc::ptr_eq(&d[0], &d[4]), "F5 shares F1's model");
        let nu = shoal_core::Vec5::new(1.0, 0.2, -0.3, 0.05, 0.1);
        let (t, scale) = (12.5, draws.disturbance_scale);
        let unseeded = s.validate().unwrap();
        for k in [0, 4] {
            let want = unseeded.followers[k].disturbance.force(t, &nu) * scale;
            assert_eq!(d[k].force(t, &nu), want, "F{}", k + 1);
        }
    }

    #[test]
    fn sharded_and_merged_equals_unsharded() {
        check_shards_merge(small());
    }

    #[test]
    fn a_sweep_drawing_the_network_merges_from_shards_and_draws_per_seed() {
        let s = small_with_network();
        check_shards_merge(s.clone());
        let rows = run_sweep(&s, Shard::ALL, &|_, _| {}).unwrap();
        // drawn per seed, within the ranges, applied (another seed, another network)
        assert!(rows
            .iter()
            .all(|r| r.loss.is_some_and(|p| (0.0..0.6).contains(&p))));
        assert!(rows
            .iter()
            .all(|r| r.latency.is_some_and(|l| (0.0..0.3).contains(&l))));
        assert!(rows.windows(2).all(|w| w[0].loss != w[1].loss));
        // the draws before the network's are those of the sweep without it
        let plain = run_sweep(&small(), Shard::ALL, &|_, _| {}).unwrap();
        for (a, b) in rows.iter().zip(&plain) {
            assert_eq!(
                (a.max_initial_offset, a.disturbance_scale, a.mass_scale),
                (b.max_initial_offset, b.disturbance_scale, b.mass_scale)
            );
            assert_eq!((b.loss, b.latency), (None, None));
        }
        // and the network changed the outcome
        assert!(rows
            .iter()
            .zip(&plain)
            .any(|(a, b)| a.saturated_share != b.saturated_share));
    }

    fn check_shards_merge(s: Scenario) {
        let spec = s.sweep.clone().unwrap();
        let whole = run_sweep(&s, Shard::ALL, &|_, _| {}).unwrap();
        let whole_csv = rows_to_csv(&whole).unwrap();
        let whole_summary =
            serde_json::to_string(&summarise(&s.name, &spec, Shard::ALL, &whole)).unwrap();
        let parts: Vec<(SweepSummary, Vec<SweepRow>)> = (1..=3)
            .map(|i| {
                let shard = Shard { index: i, count: 3 };
                let rows = run_sweep(&s, shard, &|_, _| {}).unwrap();
                // through the files' own format, as `shoal sweep merge` reads them
                let rows = rows_from_csv(&rows_to_csv(&rows).unwrap()).unwrap();
                (summarise(&s.name, &spec, shard, &rows), rows)
            })
            .collect();
        let (summary, rows) = merge(&parts).unwrap();
        assert_eq!(rows_to_csv(&rows).unwrap(), whole_csv);
        assert_eq!(serde_json::to_string(&summary).unwrap(), whole_summary);
        // and a missing or repeated shard is refused
        assert!(merge(&parts[..2]).is_err());
        let twice = vec![parts[0].clone(), parts[0].clone(), parts[2].clone()];
        assert!(merge(&twice).is_err());
    }

    #[test]
    fn deterministic_whatever_the_thread_count() {
        let s = small();
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let four = rayon::ThreadPoolBuilder::new()
            .num_threads(4)
            .build()
            .unwrap();
        let a = one.install(|| run_sweep(&s, Shard::ALL, &|_, _| {}).unwrap());
        let b = four.install(|| run_sweep(&s, Shard::ALL, &|_, _| {}).unwrap());
        assert_eq!(rows_to_csv(&a).unwrap(), rows_to_csv(&b).unwrap());
        // the draws are within their ranges and differ between seeds
        assert!(a.iter().all(|r| (0.5..3.0).contains(&r.disturbance_scale)));
        assert!(a
            .iter()
            .all(|r| (0.9..1.3).contains(&r.mass_scale) && r.max_initial_offset <= 2.0));
        assert!(a
            .windows(2)
            .all(|w| w[0].disturbance_scale != w[1].disturbance_scale));
    }

    #[test]
    fn a_failed_run_names_its_vehicle_time_and_kind_and_the_summary_counts_them() {
        // the shipped sweep's seeds 10-15 over 7 s: in five a follower pitches over (J2's
        // singularity at θ = 90°, which stops the run), seed 15 runs to the end. Regression pin:
        // "five of six" is this program's own output on these draws (no external reference);
        // it holds the draws and the dynamics still, while what this test proves is that each
        // failed row names its vehicle, time and kind and that the summary counts them
        let mut s =
            Scenario::from_toml(include_str!("../../../scenarios/paper-sweep.toml")).unwrap();
        s.simulation.horizon = 7.0;
        let spec = s.sweep.as_mut().unwrap();
        spec.first_seed = 10;
        spec.runs = 6;
        let spec = spec.clone();
        let rows = run_sweep(&s, Shard::ALL, &|_, _| {}).unwrap();
        let failed: Vec<_> = rows.iter().filter(|r| r.diverged).collect();
        assert_eq!(failed.len(), 5, "{rows:?}");
        let names: Vec<String> = s.followers.iter().map(|f| f.name.clone()).collect();
        for r in &failed {
            assert_eq!(r.failure.as_deref(), Some("singular_pitch"), "{r:?}");
            assert!(names.contains(r.failed_vehicle.as_ref().unwrap()), "{r:?}");
            let t = r.failed_at.unwrap();
            assert!(t > 0.0 && t < 7.0, "{r:?}");
            assert_eq!(r.settle_time, None);
        }
        let ok = rows.iter().find(|r| !r.diverged).unwrap();
        assert_eq!(
            (&ok.failed_vehicle, ok.failed_at, &ok.failure),
            (&None, None, &None)
        );
        let summary = summarise(&s.name, &spec, Shard::ALL, &rows);
        assert_eq!(summary.failures.get("singular_pitch"), Some(&5));
        assert_eq!(summary.failed_at.as_ref().unwrap().n, 5);
        // and the file format keeps all of it
        assert_eq!(
            rows_to_csv(&rows_from_csv(&rows_to_csv(&rows).unwrap()).unwrap()).unwrap(),
            rows_to_csv(&rows).unwrap()
        );
    }

    #[test]
    fn sweep_csv_round_trips_awkward_names_and_refuses_other_files() {
        let row = SweepRow {
            seed: 3,
            max_initial_offset: 4.5,
            disturbance_scale: 1.25,
            mass_scale: 0.875,
            loss: Some(0.25),
            latency: None,
            settle_time: None,
            max_ec_after: f64::NAN,
            saturated_share: f64::NAN,
            diverged: true,
            failed_vehicle: Some("F1, \"port\"".into()),
            failed_at: Some(4.128),
            failure: Some("singular_pitch".into()),
        };
        let ok = SweepRow {
            seed: 4,
            settle_time: Some(15.833),
            max_ec_after: 0.0058,
            saturated_share: 0.02,
            diverged: false,
            failed_vehicle: None,
            failed_at: None,
            failure: None,
            ..row.clone()
        };
        let text = rows_to_csv(&[row.clone(), ok.clone()]).unwrap();
        assert!(text.starts_with(&(CSV_COLUMNS.join(",") + "\n")), "{text}");
        let back = rows_from_csv(&text).unwrap();
        assert_eq!(back[1], ok);
        assert_eq!(back[0].failed_vehicle, row.failed_vehicle);
        assert!(back[0].max_ec_after.is_nan());
        assert_eq!(rows_to_csv(&back).unwrap(), text);
        // no rows: still the header
        assert_eq!(rows_to_csv(&[]).unwrap(), CSV_COLUMNS.join(",") + "\n");
        // another file, an older sweep.csv (8 columns), a broken line: refused, with the line
        assert!(rows_from_csv("a,b\n1,2\n")
            .unwrap_err()
            .to_string()
            .contains("not a sweep.csv"));
        let old = "seed,max_initial_offset,disturbance_scale,mass_scale,settle_time,max_ec_after,saturated_share,diverged\n";
        assert!(rows_from_csv(old).is_err());
        let broken = text.replacen("0.875", "heavy", 1);
        assert!(
            rows_from_csv(&broken)
                .unwrap_err()
                .to_string()
                .starts_with("line 2"),
            "{broken}"
        );
    }

    #[test]
    fn shard_parsing() {
        assert_eq!(Shard::parse("2/5").unwrap(), Shard { index: 2, count: 5 });
        assert!(Shard::parse("0/5").is_err());
        assert!(Shard::parse("6/5").is_err());
        assert!(Shard::parse("a/5").is_err());
        assert!(Shard::parse("3").is_err());
        let s = Shard { index: 2, count: 3 };
        assert_eq!(
            (0..9).filter(|&k| s.owns(k)).collect::<Vec<_>>(),
            vec![1, 4, 7]
        );
    }
}
