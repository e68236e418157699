//! Where the fleet's time-only inputs come from, step by step: the leader states and the
//! disturbances' time parts (the terms of τ_d that depend on t alone, shared by every follower
//! with the same disturbance model).
//!
//! Neither depends on the followers, so a small fleet (too small to step its followers in
//! parallel) can have them computed *ahead* on a second core while the main thread steps the
//! followers: [`LeaderFeed::ahead`]. Both feeds evaluate the same [`TimeInputs::eval`] at
//! t = n · dt in the same order, so the results are bit-identical (tested).
//!
//! The chunks circulate in a [`handoff`](crate::handoff) pool made once: the feed never
//! allocates while it runs. They are long (up to [`CHUNK_STEPS`] steps) because every hand-over
//! wakes the producer thread, which on a VM costs several µs.

use crate::estimators::EstimatorNetwork;
use crate::handoff::{self, Drainer};
use shoal_core::blocks::estimator::{EstimatorRates, EstimatorRatesOf};
use shoal_core::disturbance::DisturbanceModel;
use shoal_core::lane::F64x4;
use shoal_core::leader::{Leader, LeaderState};
use shoal_core::{CoreError, Vec5};
use std::sync::Arc;
use std::thread::JoinHandle;

/// Most steps per chunk handed from the producer thread to the fleet.
const CHUNK_STEPS: usize = 2048;
/// A chunk's size is kept under this (many leaders: fewer steps per chunk).
const CHUNK_BYTES: usize = 1 << 20;
/// Chunks in flight (the producer is at most this many chunks ahead).
const CHUNKS_AHEAD: usize = 2;

/// The inputs of a step that depend on time only.
#[derive(Clone, Default)]
pub(crate) struct TimeInputs {
    pub(crate) leaders: Vec<Leader>,
    /// Per leader, the first leader before it whose path moves as its own (the same
    /// `Path::motion_key`): its state is that one's attitude and rates at its own position.
    moving_as: Vec<Option<usize>>,
    /// The distinct disturbance models, in the fleet's group order.
    pub(crate) disturbances: Vec<Arc<dyn DisturbanceModel>>,
}

impl TimeInputs {
    /// The inputs of `leaders` and of the distinct disturbance models `disturbances`.
    pub(crate) fn new(leaders: Vec<Leader>, disturbances: Vec<Arc<dyn DisturbanceModel>>) -> Self {
        let keys: Vec<Option<String>> = leaders.iter().map(|l| l.path().motion_key()).collect();
        let moving_as = keys
            .iter()
            .enumerate()
            .map(|(j, key)| {
                let key = key.as_ref()?;
                keys[..j].iter().position(|k| k.as_ref() == Some(key))
            })
            .collect();
        TimeInputs {
            leaders,
            moving_as,
            disturbances,
        }
    }

    /// The leader states and the disturbances' time parts at t; on failure, the failing
    /// leader's index.
    fn eval(
        &mut self,
        t: f64,
        states: &mut [LeaderState],
        time_parts: &mut [Option<Vec5>],
    ) -> Result<(), (usize, CoreError)> {
        for (j, leader) in self.leaders.iter_mut().enumerate() {
            states[j] = match self.moving_as[j] {
                // (an earlier leader: its state is this step's)
                Some(first) => leader.state_moving_as(t, &states[first]),
                None => leader.state(t).map_err(|cause| (j, cause))?,
            };
        }
        for (slot, d) in time_parts.iter_mut().zip(&self.disturbances) {
            *slot = d.time_part(t);
        }
        Ok(())
    }
}

/// What a row holds: `m` leader states, `g` disturbance time parts and, when the followers'
/// estimators are stepped with the leaders ([`EstimatorNetwork`]), the rates of (9) of
/// `sets` lane sets (in their lanes) and of `alone` followers stepped alone.
#[derive(Clone, Copy, PartialEq, Eq)]
struct RowShape {
    m: usize,
    g: usize,
    sets: usize,
    alone: usize,
}

impl RowShape {
    /// Leaders and time parts alone.
    fn of_leaders(m: usize, g: usize) -> Self {
        RowShape {
            m,
            g,
            sets: 0,
            alone: 0,
        }
    }

    /// The bytes of one row.
    fn bytes(&self) -> usize {
        self.m * std::mem::size_of::<LeaderState>()
            + self.g * std::mem::size_of::<Option<Vec5>>()
            + self.sets * std::mem::size_of::<EstimatorRatesOf<F64x4>>()
            + self.alone * std::mem::size_of::<EstimatorRates>()
    }
}

/// One step's inputs, as a [`LeaderFeed`] hands them out.
#[derive(Clone, Copy)]
pub(crate) struct Row<'a> {
    /// The leaders' states.
    pub(crate) states: &'a [LeaderState],
    /// The distinct disturbance models' time parts.
    pub(crate) time_parts: &'a [Option<Vec5>],
    /// The followers' estimator rates, when the feed steps their estimators: per lane set,
    /// then per follower stepped alone ([`EstimatorNetwork::step`]).
    pub(crate) rates: Option<(&'a [EstimatorRatesOf<F64x4>], &'a [EstimatorRates])>,
}

/// One step's inputs, to be written.
struct RowMut<'a> {
    states: &'a mut [LeaderState],
    time_parts: &'a mut [Option<Vec5>],
    lane_rates: &'a mut [EstimatorRatesOf<F64x4>],
    rates: &'a mut [EstimatorRates],
}

/// Consecutive steps' inputs, one row per step ([`RowShape`]), row-major.
struct Rows {
    shape: RowShape,
    states: Vec<LeaderState>,
    time_parts: Vec<Option<Vec5>>,
    lane_rates: Vec<EstimatorRatesOf<F64x4>>,
    rates: Vec<EstimatorRates>,
}

impl Rows {
    /// `rows` rows of defaults.
    fn new(shape: RowShape, rows: usize) -> Self {
        Rows {
            shape,
            states: vec![LeaderState::default(); rows * shape.m],
            time_parts: vec![None; rows * shape.g],
            lane_rates: vec![EstimatorRatesOf::default(); rows * shape.sets],
            rates: vec![EstimatorRates::default(); rows * shape.alone],
        }
    }

    /// Row k.
    #[inline]
    fn row(&self, k: usize) -> Row<'_> {
        let RowShape { m, g, sets, alone } = self.shape;
        Row {
            states: &self.states[k * m..(k + 1) * m],
            time_parts: &self.time_parts[k * g..(k + 1) * g],
            rates: (sets + alone > 0).then(|| {
                (
                    &self.lane_rates[k * sets..(k + 1) * sets],
                    &self.rates[k * alone..(k + 1) * alone],
                )
            }),
        }
    }

    /// Row k, to be written.
    fn row_mut(&mut self, k: usize) -> RowMut<'_> {
        let RowShape { m, g, sets, alone } = self.shape;
        RowMut {
            states: &mut self.states[k * m..(k + 1) * m],
            time_parts: &mut self.time_parts[k * g..(k + 1) * g],
            lane_rates: &mut self.lane_rates[k * sets..(k + 1) * sets],
            rates: &mut self.rates[k * alone..(k + 1) * alone],
        }
    }

    /// Keeps the first `rows` rows.
    fn truncate(&mut self, rows: usize) {
        let shape = self.shape;
        self.states.truncate(rows * shape.m);
        self.time_parts.truncate(rows * shape.g);
        self.lane_rates.truncate(rows * shape.sets);
        self.rates.truncate(rows * shape.alone);
    }
}

/// A block of consecutive steps' inputs.
struct Chunk {
    rows: Rows,
    /// Steps that were computed (all, unless a leader failed).
    steps: usize,
    /// The failure that ended the feed: (leader index, cause) at step `steps` of this chunk.
    error: Option<(usize, CoreError)>,
}

/// The source of the time-only inputs of each step.
pub(crate) enum LeaderFeed {
    /// Evaluated on the calling thread, one step at a time.
    Inline(TimeInputs),
    /// Evaluated ahead on a producer thread, in chunks.
    Ahead(Box<Ahead>),
    /// Read from a table computed once for several runs ([`SharedTimeInputs`]).
    Shared(Box<SharedFeed>),
}

/// The time-only inputs of the first steps of a scenario, t = n·dt for n = 0, 1, …, computed
/// once and read by every run that shares them: the runs of a sweep differ in their followers
/// (start positions, masses, the disturbance's factor), never in their leaders or in the time
/// terms of their disturbances, and evaluating those was a quarter of each run's work.
///
/// The table holds at most a bounded number of bytes (the sweep's bound: 256 MiB); a run longer
/// than the table evaluates the steps after it itself, starting from the leaders' state at the
/// table's end (their heading unwrapping included), so that the result is the same bit for bit.
pub struct SharedTimeInputs {
    dt: f64,
    /// Rows computed.
    rows: usize,
    table: Rows,
    /// The failure at row `rows`, if a leader failed there.
    error: Option<(usize, CoreError)>,
    /// The inputs as they stand after the last row: where a longer run goes on from.
    after: TimeInputs,
}

impl SharedTimeInputs {
    /// The inputs of steps 0 ..= `steps` (or as many of them as `max_bytes` holds, or up to a
    /// leader's failure).
    pub(crate) fn new(mut inputs: TimeInputs, dt: f64, steps: u64, max_bytes: usize) -> Self {
        let (m, g) = (inputs.leaders.len(), inputs.disturbances.len());
        let wanted = usize::try_from(steps).map_or(usize::MAX, |s| s.saturating_add(1));
        let shape = RowShape::of_leaders(m, g);
        let capacity = wanted.min(max_bytes / shape.bytes().max(1));
        let mut table = Rows::new(shape, capacity);
        let mut rows = 0;
        let mut error = None;
        while rows < capacity {
            let t = rows as f64 * dt;
            let row = table.row_mut(rows);
            if let Err(e) = inputs.eval(t, row.states, row.time_parts) {
                error = Some(e);
                break;
            }
            rows += 1;
        }
        table.truncate(rows);
        SharedTimeInputs {
            dt,
            rows,
            table,
            error,
            after: inputs,
        }
    }

    /// Steps the table holds.
    pub fn steps(&self) -> usize {
        self.rows
    }

    /// Whether a fleet with these inputs and step can read this table: the same number of
    /// leaders and disturbance groups, the same dt, and the same first row bit for bit.
    pub(crate) fn fits(&self, inputs: &TimeInputs, dt: f64) -> bool {
        let RowShape { m, g, .. } = self.table.shape;
        if inputs.leaders.len() != m
            || inputs.disturbances.len() != g
            || dt.to_bits() != self.dt.to_bits()
        {
            return false;
        }
        let mut own = inputs.clone();
        let mut states = vec![LeaderState::default(); m];
        let mut parts = vec![None; g];
        match own.eval(0.0, &mut states, &mut parts) {
            Err(_) => self.rows == 0 && self.error.is_some(),
            Ok(()) if self.rows == 0 => false,
            Ok(()) => {
                let same_state = |a: &LeaderState, b: &LeaderState| {
                    let bits = |v: &Vec5| v.map(f64::to_bits);
                    bits(&a.phi) == bits(&b.phi) && bits(&a.phi_dot) == bits(&b.phi_dot)
                };
                let same_part = |a: &Option<Vec5>, b: &Option<Vec5>| match (a, b) {
                    (Some(a), Some(b)) => a.map(f64::to_bits) == b.map(f64::to_bits),
                    (None, None) => true,
                    _ => false,
                };
                let first = self.table.row(0);
                states
                    .iter()
                    .zip(first.states)
                    .all(|(a, b)| same_state(a, b))
                    && parts
                        .iter()
                        .zip(first.time_parts)
                        .all(|(a, b)| same_part(a, b))
            }
        }
    }
}

/// A run's reading position in a [`SharedTimeInputs`], and its own inputs once past its end.
pub(crate) struct SharedFeed {
    table: Arc<SharedTimeInputs>,
    /// Rows handed out (past the table's end: its rows + 1).
    n: usize,
    /// Past the table: the table's inputs after its last row, evaluated here.
    rest: Option<TimeInputs>,
}

impl SharedFeed {
    pub(crate) fn new(table: Arc<SharedTimeInputs>) -> Self {
        SharedFeed {
            table,
            n: 0,
            rest: None,
        }
    }

    /// Hands out the next row: read in place in the table ([`Self::current`]), or past its end
    /// evaluated into `states` and `time_parts`.
    fn next(
        &mut self,
        t: f64,
        states: &mut [LeaderState],
        time_parts: &mut [Option<Vec5>],
    ) -> Result<(), (usize, CoreError)> {
        let table = &*self.table;
        if self.n < table.rows {
            self.n += 1;
            return Ok(());
        }
        if let Some(err) = &table.error {
            return Err(err.clone());
        }
        self.n = table.rows + 1;
        self.rest
            .get_or_insert_with(|| table.after.clone())
            .eval(t, states, time_parts)
    }

    /// The row handed out last, if it is one of the table's.
    fn current(&self) -> Option<Row<'_>> {
        let table = &*self.table;
        let k = self.n.checked_sub(1).filter(|&k| k < table.rows)?;
        Some(table.table.row(k))
    }
}

pub(crate) struct Ahead {
    chunks: Drainer<Chunk>,
    /// The chunk being handed out.
    current: Option<Chunk>,
    /// Rows of `current` handed out: the last one is row `pos − 1`.
    pos: usize,
    producer: Option<JoinHandle<()>>,
    /// The producer steps the followers' estimators too.
    estimators: bool,
}

impl LeaderFeed {
    /// A feed computing on a producer thread the inputs at t = n·dt, n = 0, 1, …, and with
    /// `estimators` the followers' estimator rates of each step (the network stepped there).
    /// If no thread can be started, the feed falls back to [`LeaderFeed::Inline`] (and the
    /// estimators are the followers' own again: [`Self::steps_estimators`]).
    pub(crate) fn ahead(
        inputs: TimeInputs,
        dt: f64,
        mut estimators: Option<EstimatorNetwork>,
    ) -> Self {
        let (m, g) = (inputs.leaders.len(), inputs.disturbances.len());
        let shape = match &estimators {
            Some(net) => RowShape {
                sets: net.lane_sets(),
                alone: net.alone(),
                ..RowShape::of_leaders(m, g)
            },
            None => RowShape::of_leaders(m, g),
        };
        let with_estimators = estimators.is_some();
        let steps = (CHUNK_BYTES / shape.bytes().max(1)).clamp(16, CHUNK_STEPS);
        let mut moved = inputs.clone();
        // a fixed set of chunks circulates, made here: none once the feed runs
        let (filler, drainer) = handoff::pool(
            (0..CHUNKS_AHEAD + 1).map(|_| Chunk {
                rows: Rows::new(shape, steps),
                steps: 0,
                error: None,
            }),
            1,
        );
        let producer = std::thread::Builder::new()
            .name("shoal-leaders".into())
            .spawn(move || {
                crate::helper_thread::yield_to_the_stepping_thread();
                let mut n: u64 = 0;
                // `None`: the fleet hung up (run over or failed): stop
                while let Some(mut chunk) = filler.take_empty() {
                    chunk.steps = 0;
                    chunk.error = None;
                    for k in 0..steps {
                        let t = n as f64 * dt;
                        let row = chunk.rows.row_mut(k);
                        if let Err(e) = moved.eval(t, row.states, row.time_parts) {
                            chunk.error = Some(e);
                            break;
                        }
                        if let Some(net) = &mut estimators {
                            net.step(row.states, row.lane_rates, row.rates);
                        }
                        chunk.steps += 1;
                        n += 1;
                    }
                    let failed = chunk.error.is_some();
                    if filler.send(chunk).is_err() || failed {
                        return;
                    }
                }
            });
        match producer {
            Ok(handle) => LeaderFeed::Ahead(Box::new(Ahead {
                chunks: drainer,
                current: None,
                pos: 0,
                producer: Some(handle),
                estimators: with_estimators,
            })),
            Err(_) => LeaderFeed::Inline(inputs),
        }
    }

    /// Whether the feed steps the followers' estimators too (its rows carry their rates).
    pub(crate) fn steps_estimators(&self) -> bool {
        matches!(self, LeaderFeed::Ahead(a) if a.estimators)
    }

    /// Makes the inputs of the next step (at t) [`Self::current`]: a feed computing them on the
    /// calling thread writes them into `states` and `time_parts`, one reading them from a chunk
    /// or a table leaves them there (no copy per step). On failure, the failing leader's index.
    pub(crate) fn next(
        &mut self,
        t: f64,
        states: &mut [LeaderState],
        time_parts: &mut [Option<Vec5>],
    ) -> Result<(), (usize, CoreError)> {
        match self {
            LeaderFeed::Inline(inputs) => inputs.eval(t, states, time_parts),
            LeaderFeed::Ahead(a) => a.next(),
            LeaderFeed::Shared(s) => s.next(t, states, time_parts),
        }
    }

    /// The inputs [`Self::next`] made current: in a chunk or a table where they are, else in
    /// `own` (the buffers `next` writes into, which hold their defaults before the first step;
    /// no estimator rates there).
    #[inline]
    pub(crate) fn current<'a>(&'a self, own: (&'a [LeaderState], &'a [Option<Vec5>])) -> Row<'a> {
        let found = match self {
            LeaderFeed::Inline(_) => None,
            LeaderFeed::Ahead(a) => a.current(),
            LeaderFeed::Shared(s) => s.current(),
        };
        found.unwrap_or(Row {
            states: own.0,
            time_parts: own.1,
            rates: None,
        })
    }
}

impl Ahead {
    /// Moves to the next row, receiving the next chunk when this one is used up.
    fn next(&mut self) -> Result<(), (usize, CoreError)> {
        loop {
            if let Some(chunk) = &self.current {
                if self.pos < chunk.steps {
                    self.pos += 1;
                    return Ok(());
                }
                if let Some(err) = &chunk.error {
                    return Err(err.clone());
                }
            }
            if let Some(used) = self.current.take() {
                self.chunks.give_back(used);
            }
            match self.chunks.recv() {
                Some(chunk) => {
                    self.current = Some(chunk);
                    self.pos = 0;
                }
                // the producer only stops early after sending its failure, so this is a panic
                // in a path: re-raise it here
                None => match self.producer.take().map(JoinHandle::join) {
                    Some(Err(panic)) => std::panic::resume_unwind(panic),
                    _ => unreachable!("the leader producer stopped without a failure"),
                },
            }
        }
    }

    /// The row handed out last, in the chunk being handed out.
    #[inline]
    fn current(&self) -> Option<Row<'_>> {
        let chunk = self.current.as_ref()?;
        Some(chunk.rows.row(self.pos.checked_sub(1)?))
    }
}

impl Drop for Ahead {
    fn drop(&mut self) {
        // hang up first so that a producer waiting for an empty chunk wakes and returns
        self.chunks.close();
        if let Some(h) = self.producer.take() {
            let _ = h.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::LeaderSpec;

    /// A leader of `[[leaders]]` TOML.
    fn leader(toml_text: &str) -> Leader {
        let spec: LeaderSpec = toml::from_str(toml_text).unwrap();
        Leader::new(Arc::new(spec.path().unwrap()))
    }

    /// A formation of formula leaders (the paths `shoal gen fleet` writes: the same motion at
    /// offsets), two of sine axes moving alike, one of its own and one preset of the paper's.
    /// Formula paths move alike when their derivatives' texts are the same, whatever the signs
    /// of their offsets (a subtracted constant's `- 0.0` is dropped from the derivative).
    fn formation() -> Vec<Leader> {
        let formula = |dx: &str, dy: &str| {
            leader(&format!(
                "name = 'F'\nx = '0.5*t {dx}'\ny = '50*sin(2*pi*t/600) {dy}'\nz = '0.05*t + 1'"
            ))
        };
        let sine = |c: f64| {
            leader(&format!(
                "name = 'S'\nx = {{ rate = 0.6, offset = {c} }}\n\
                 y = {{ amplitude = 280.0, period = 1120.0, offset = 3.5 }}\nz = -1.0"
            ))
        };
        vec![
            formula("+ 5.528", "+ 0"),
            sine(0.0),
            formula("- 6.386", "+ 5.85"),
            leader("name = 'O'\nx = '0.5*t'\ny = '40*sin(2*pi*t/600)'\nz = '0.05*t'"),
            sine(-21.0),
            leader("name = 'P'\npreset = 'paper_l7'"),
            formula("+ 0.862", "- 9.822"),
            formula("+ 1", "- 1.5"),
        ]
    }

    #[test]
    fn leaders_moving_as_one_formation_are_found_by_their_motion_and_no_others() {
        let inputs = TimeInputs::new(formation(), Vec::new());
        assert_eq!(
            inputs.moving_as,
            [None, None, Some(0), None, Some(1), None, Some(0), Some(0)]
        );
        // a path's position alone is its sample's, bit for bit
        for l in &inputs.leaders {
            for i in 0..500 {
                let t = i as f64 * 1.37;
                let p = |v: shoal_core::Vec3| v.map(f64::to_bits);
                assert_eq!(p(l.path().position(t)), p(l.path().sample(t).p), "{t}");
            }
        }
    }

    /// The states of leaders taken from an earlier one moving alike are their own, bit for bit,
    /// at every step.
    #[test]
    fn a_formation_read_from_its_first_leader_has_every_leader_own_state() {
        let mut shared = TimeInputs::new(formation(), Vec::new());
        let mut alone = shared.clone();
        alone.moving_as = vec![None; alone.leaders.len()];
        assert!(
            shared.moving_as.iter().any(Option::is_some),
            "nothing shared"
        );
        let m = shared.leaders.len();
        let (mut a, mut b) = (
            vec![LeaderState::default(); m],
            vec![LeaderState::default(); m],
        );
        for n in 0..5000 {
            let t = n as f64 * 0.11;
            shared.eval(t, &mut a, &mut []).unwrap();
            alone.eval(t, &mut b, &mut []).unwrap();
            for (j, (x, y)) in a.iter().zip(&b).enumerate() {
                let bits = |s: &LeaderState| (s.phi.map(f64::to_bits), s.phi_dot.map(f64::to_bits));
                assert_eq!(bits(x), bits(y), "leader {j} at t = {t}");
            }
        }
    }

    /// A formation that climbs vertically has no heading: the first of its leaders is named,
    /// as when each is evaluated alone.
    #[test]
    fn a_vertical_formation_names_its_first_leader() {
        let vertical = |dx: f64| leader(&format!("name = 'V'\nx = {dx}\ny = 0.0\nz = 't'"));
        let mut inputs = TimeInputs::new(
            vec![
                leader("name = 'P'\npreset = 'paper_l6'"),
                vertical(1.0),
                vertical(2.0),
            ],
            Vec::new(),
        );
        assert_eq!(inputs.moving_as, [None, None, Some(1)]);
        let mut states = vec![LeaderState::default(); 3];
        let err = inputs.eval(0.0, &mut states, &mut []).unwrap_err();
        assert!(
            matches!(err, (1, CoreError::VerticalLeader { .. })),
            "{err:?}"
        );
    }
}
