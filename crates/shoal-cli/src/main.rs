//! `shoal`: distributed containment control of AUV fleets (Yin, Yan & Xu 2024).

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use shoal_core::params::{
    AlphaDerivative, AlphaFeedforward, AuxiliaryVariant, E2Reference, EstimatorStart,
    EstimatorStep, ObserverVariant, Reference, VirtualControlForm,
};
use shoal_core::plant::Integrator;
use shoal_core::Vec5;
use shoal_sim::{
    claims_table, ClaimRow, ClaimStatus, ClaimTally, CsvSink, Model, RunMetrics, Scenario,
    ScenarioError,
};
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

mod check;
mod compare;
mod cpu;
mod export;
mod interrupt;
#[cfg(feature = "live")]
mod live;
mod net;
mod output;
mod plot;
mod robustness;
mod supervise;
mod sweep;
#[cfg(feature = "mcap")]
mod viewer;

#[derive(Parser)]
#[command(
    name = "shoal",
    version,
    about = "Distributed containment control of AUV fleets (Yin, Yan & Xu 2024)"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a scenario (the embedded paper scenario when no FILE is given) and write its outputs.
    Run(RunArgs),
    /// Parse and validate a scenario without running it; print the fleet, the graph and the
    /// conditions of the paper's theorems.
    Check(CheckArgs),
    /// Generate scenarios (`shoal gen fleet --followers N --leaders M --seed S`).
    #[command(subcommand)]
    Gen(GenCommand),
    /// A Monte Carlo study over seeds (the scenario's [sweep] section); `sweep merge` joins shards.
    Sweep(SweepArgs),
    /// Run one scenario under several controller variants (ablations) and compare them.
    Compare(CompareArgs),
    /// Run one scenario over a grid of networks (TDMA cycle, loss, latency, hold or
    /// prediction): a heat map, and how bad the network may be before the fleet leaves the hull.
    Robustness(RobustnessArgs),
    /// Re-render the figures and report of a saved run from its timeseries.csv and summary.json.
    Plot(PlotArgs),
    /// Write a saved run as an MCAP file for Foxglove or rerun (`--mcap FILE`; a build with
    /// `--features mcap`).
    Export(export::ExportArgs),
    /// Print the embedded paper scenario (a starting point for your own scenario files).
    Scenario,
    /// One follower as its own process on the fleet's network (Zenoh).
    Agent(net::AgentArgs),
    /// One follower's simulated vehicle as its own process, driven over the network by an
    /// agent with `--plant external`.
    Plant(net::PlantArgs),
    /// The virtual leaders as one process on the fleet's network.
    Leaders(net::LeadersArgs),
    /// A Zenoh router enforcing the fleet's access control.
    Router(net::RouterArgs),
    /// Start the leaders and one `shoal agent` process per follower on loopback, collect their
    /// telemetry and write the same outputs as `shoal run`.
    Fleet(net::FleetArgs),
}

#[derive(clap::Args)]
#[command(args_conflicts_with_subcommands = true)]
struct SweepArgs {
    #[command(subcommand)]
    action: Option<SweepAction>,
    /// Scenario file with a [sweep] section.
    file: Option<PathBuf>,
    /// Run only shard I of N (1-based, e.g. a Slurm array task: --shard $SLURM_ARRAY_TASK_ID/N).
    #[arg(long)]
    shard: Option<String>,
    /// Output directory (sweep.csv, sweep_summary.json).
    #[arg(long, default_value = "sweep")]
    out: PathBuf,
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
    /// No progress bar.
    #[arg(long, short)]
    quiet: bool,
    /// Keep the rows already in OUT/sweep.csv (or OUT.interrupted/sweep.csv, left by an
    /// interrupted sweep) and run only the seeds they lack; with neither, run every seed.
    #[arg(long)]
    resume: bool,
    #[command(flatten)]
    controller: ControllerOverrides,
}

#[derive(Subcommand)]
enum SweepAction {
    /// Join the outputs of shards 1…N into the result one machine would have written.
    Merge {
        /// Output directory of the merged sweep.
        #[arg(long)]
        out: PathBuf,
        /// The shards' output directories.
        #[arg(required = true)]
        shards: Vec<PathBuf>,
    },
}

#[derive(Subcommand)]
enum GenCommand {
    /// A random fleet: M leaders on a moving sphere, N followers scattered around it, a sparse
    /// directed graph satisfying Assumption 1 with cycles among followers.
    Fleet {
        /// Number of followers N.
        #[arg(long)]
        followers: usize,
        /// Number of leaders M.
        #[arg(long, default_value_t = 4)]
        leaders: usize,
        /// Seed (the same seed gives the same file on every machine).
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Simulated time of the scenario (s).
        #[arg(long, default_value_t = 100.0)]
        horizon: f64,
        /// Mean in-degree of the graph.
        #[arg(long, default_value_t = 2.5)]
        mean_in_degree: f64,
        /// Write to this file instead of standard output.
        #[arg(long, short)]
        out: Option<PathBuf>,
    },
}

#[derive(clap::Args)]
struct CompareArgs {
    /// Scenario file (TOML). Default: the embedded paper scenario.
    file: Option<PathBuf>,
    /// Output directory: compare.csv, compare.png/.svg, and a section of its report.html if
    /// there is one (run `shoal run --out DIR` first to get the report).
    #[arg(long, default_value = "results")]
    out: PathBuf,
    /// Comma-separated variants (default: all): full, no-observer, no-aux, paper-aux, no-td,
    /// centralised, paper-alpha, scenario.
    #[arg(long)]
    variants: Option<String>,
    /// Override the horizon (s).
    #[arg(long)]
    horizon: Option<f64>,
    /// No figures (and no report section).
    #[arg(long)]
    no_figures: bool,
}

#[derive(clap::Args)]
struct RobustnessArgs {
    /// Scenario file (TOML). Default: the embedded paper scenario.
    file: Option<PathBuf>,
    /// Output directory: robustness.csv, robustness_limits.json, robustness.png/.svg.
    #[arg(long, default_value = "robustness")]
    out: PathBuf,
    /// TDMA cycles (s, comma-separated; 0 = every vehicle sends every step). The slot is the
    /// cycle over the number of vehicles someone hears.
    #[arg(
        long,
        default_value = "0,0.35,0.7,1.4,3.5,7,14",
        allow_hyphen_values = true
    )]
    cycles: String,
    /// Bernoulli loss probabilities (comma-separated).
    #[arg(long, default_value = "0,0.1,0.3,0.5,0.7", allow_hyphen_values = true)]
    losses: String,
    /// Fixed latencies (s, comma-separated), beside the travel time at 1500 m/s.
    #[arg(long, default_value = "0,0.5", allow_hyphen_values = true)]
    latencies: String,
    /// Compensation modes (comma-separated; default both).
    #[arg(long, value_enum, value_delimiter = ',')]
    compensation: Vec<shoal_sim::comm::Compensation>,
    /// Override the horizon (s).
    #[arg(long)]
    horizon: Option<f64>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
    /// No heat map.
    #[arg(long)]
    no_figures: bool,
    /// No progress bar.
    #[arg(long, short)]
    quiet: bool,
}

#[derive(clap::Args)]
struct PlotArgs {
    /// A run's output directory (holding timeseries.csv and summary.json).
    dir: PathBuf,
    /// Skip the fleet animation.
    #[arg(long)]
    no_gif: bool,
    /// Follower and channel of Fig. 7, e.g. `F3:x` (channels x, y, z, theta, psi).
    #[arg(long)]
    observer: Option<String>,
}

#[derive(clap::Args)]
struct CheckArgs {
    /// Scenario file (TOML). Default: the embedded paper scenario.
    file: Option<PathBuf>,
    /// Treat a violated theorem condition as an error (exit code 2).
    #[arg(long)]
    strict: bool,
    /// Switching graph: check the union of the phases over every window of this length (s);
    /// default one cycle of a repeating schedule, else the horizon.
    #[arg(long, value_name = "SECONDS")]
    window: Option<f64>,
    /// Check what seed K of the file's [sweep] draws (start offsets, masses, disturbance).
    #[arg(long, value_name = "K")]
    sweep_seed: Option<u64>,
    #[command(flatten)]
    controller: ControllerOverrides,
}

#[derive(clap::Args)]
struct RunArgs {
    /// Scenario file (TOML). Default: the paper's Section 4 scenario, embedded.
    file: Option<PathBuf>,
    /// Output directory; replaced atomically when the run completes.
    #[arg(long, default_value = "results")]
    out: PathBuf,
    /// Recording interval of timeseries.csv in seconds (a multiple of dt).
    #[arg(long)]
    record_every: Option<f64>,
    /// Override the simulated horizon (s).
    #[arg(long)]
    horizon: Option<f64>,
    #[command(flatten)]
    controller: ControllerOverrides,
    /// Only these column groups in timeseries.csv (comma-separated: eta, nu, errors, tau,
    /// tau_cmd, q, qhat, gamma, hull, leaders); needs --no-figures. Metrics are unaffected.
    #[arg(long)]
    columns: Option<String>,
    /// Run what seed K of the scenario's [sweep] section draws (offsets, disturbance and mass
    /// factors), with every output: the row K of `shoal sweep`, to plot and inspect.
    #[arg(long, value_name = "K")]
    sweep_seed: Option<u64>,
    #[command(flatten)]
    live: LiveArgs,
    /// With --live: simulated seconds per wall-clock second (the run is paced to it).
    #[arg(long, default_value_t = 1.0, value_name = "X")]
    live_speed: f64,
    #[command(flatten)]
    outputs: OutputChoices,
}

/// `--live`: serve a run to Foxglove while it runs.
#[derive(clap::Args, Clone)]
pub(crate) struct LiveArgs {
    /// Serve the run to Foxglove (its WebSocket protocol) while it runs: the vehicles, the
    /// leaders and their hull as a 3-D scene, errors and inputs for plots (docs/outputs.md).
    /// Needs a build with `--features live`.
    #[arg(long)]
    pub live: bool,
    /// Where the live view listens (port 0: a free one, printed at start).
    #[arg(long, default_value = "127.0.0.1:8765", value_name = "HOST:PORT")]
    pub live_addr: String,
    /// With --live: wait for a client to connect before the run starts (`shoal fleet`: before
    /// its processes start).
    #[arg(long)]
    pub live_wait: bool,
}

/// A started live view (none in a build without the `live` feature).
#[cfg(feature = "live")]
pub(crate) type LiveHandle = live::LiveView;
/// A started live view (none in a build without the `live` feature).
#[cfg(not(feature = "live"))]
pub(crate) enum LiveHandle {}

/// Starts the live view `--live` asks for (paced to `speed` simulated seconds per wall-clock
/// second, or as fast as steps come) and, with `--live-wait`, waits for a client to connect.
#[cfg(feature = "live")]
pub(crate) fn start_live(args: &LiveArgs, speed: Option<f64>) -> Result<Option<LiveHandle>> {
    if !args.live {
        return Ok(None);
    }
    let (host, port) = live_address(&args.live_addr)?;
    let view = live::LiveView::start(live::LiveOptions { host, port, speed })
        .map_err(|e| BadInput(e.to_string()))?;
    eprintln!("shoal: live view on {}", view.url());
    if args.live_wait {
        eprintln!(
            "shoal: waiting for a Foxglove client (Open connection → Foxglove WebSocket → {})",
            view.url()
        );
        view.wait_for_client()
            .context("waiting for a live view client")?;
    }
    Ok(Some(view))
}

/// Without the `live` feature: `--live` is refused, saying how to get it.
#[cfg(not(feature = "live"))]
pub(crate) fn start_live(args: &LiveArgs, _speed: Option<f64>) -> Result<Option<LiveHandle>> {
    if args.live {
        live_address(&args.live_addr)?;
        return Err(BadInput(
            "--live: this shoal was built without the live view; build it with `cargo build --release --features live`".into(),
        )
        .into());
    }
    Ok(None)
}

/// Runs `f` on `sink`, teed to the live view if there is one.
pub(crate) fn with_live<S: shoal_sim::Sink + Send, R>(
    view: Option<LiveHandle>,
    sink: &mut S,
    f: impl FnOnce(&mut (dyn shoal_sim::Sink + Send)) -> R,
) -> R {
    match view {
        #[cfg(feature = "live")]
        Some(view) => f(&mut live::LiveSink::new(sink, view)),
        #[cfg(not(feature = "live"))]
        Some(never) => match never {},
        None => f(sink),
    }
}

/// `--live-addr`: HOST:PORT.
fn live_address(addr: &str) -> Result<(String, u16)> {
    let bad = || {
        BadInput(format!(
            "--live-addr {addr:?}: expected HOST:PORT, e.g. 127.0.0.1:8765"
        ))
    };
    let (host, port) = addr.rsplit_once(':').ok_or_else(bad)?;
    let port: u16 = port.parse().map_err(|_| bad())?;
    if host.is_empty() {
        return Err(bad().into());
    }
    Ok((host.to_string(), port))
}

/// The scenario's `[simulation].integrator` and `[controller]` options, overridden from the
/// command line: every option a scenario file accepts, with the same spelling.
#[derive(clap::Args, Default)]
pub(crate) struct ControllerOverrides {
    /// Override the plant integrator (`euler` is the paper's).
    #[arg(long, value_enum)]
    integrator: Option<Integrator>,
    /// Override the virtual control's feed-forward: `raw` is the printed α = −H1e1 + x̂̇1
    /// (chatters), `xhat2` the repair α = −H1e1 + x̂2.
    #[arg(long, value_enum)]
    alpha_feedforward: Option<AlphaFeedforward>,
    /// Override the shape of the virtual control in e1: `linear` (as printed) or `bounded`
    /// (its feedback part bounded per channel by `--alpha-bound`, so that a follower far from
    /// its estimate is not driven into a pitch-over).
    #[arg(long, value_enum)]
    virtual_control: Option<VirtualControlForm>,
    /// Override the bounded virtual control's bound: one number for all five channels or five
    /// separated by commas (m/s for x, y, z; rad/s for θ, ψ).
    #[arg(long, value_parser = parse_diagonal, value_name = "V|VX,VY,VZ,VTHETA,VPSI")]
    alpha_bound: Option<Vec5>,
    /// Override what e2 is taken against: `alpha` (printed) or `alpha_d` (the differentiator's
    /// filtered α).
    #[arg(long, value_enum)]
    e2_reference: Option<E2Reference>,
    /// Override the auxiliary system (35): `paper` (as printed), `bounded` (numerically sound
    /// form) or `off`.
    #[arg(long, value_enum)]
    auxiliary: Option<AuxiliaryVariant>,
    /// Override the disturbance observer (26): `super_twisting` or `off`.
    #[arg(long, value_enum)]
    observer: Option<ObserverVariant>,
    /// Override the source of α̇ in (34): `tracking_differentiator` (24) or
    /// `backward_difference`.
    #[arg(long, value_enum)]
    alpha_derivative: Option<AlphaDerivative>,
    /// Override the desired position's source: `distributed` (the estimator (9)) or
    /// `centralised` (η_d given exactly, a baseline).
    #[arg(long, value_enum)]
    reference: Option<Reference>,
    /// Override where the estimator starts: `zero` (as printed, x̂(0) = 0) or `own_state` (each
    /// follower's own pose and velocity, so that it does not chase an estimate that starts at
    /// the origin).
    #[arg(long, value_enum)]
    estimator_start: Option<EstimatorStart>,
    /// Override how a step of the estimator takes its sign terms: `explicit` (as printed) or
    /// `implicit` (at the step's end, which lands an estimate on its neighbours' consensus
    /// instead of chattering across it).
    #[arg(long, value_enum)]
    estimator_step: Option<EstimatorStep>,
}

/// One number (every channel) or five separated by commas, as a diagonal gain in a file.
fn parse_diagonal(text: &str) -> Result<Vec5, String> {
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    let numbers: Vec<f64> = parts
        .iter()
        .map(|p| {
            p.parse::<f64>()
                .map_err(|_| format!("{p:?} is not a number"))
        })
        .collect::<Result<_, _>>()?;
    match numbers.as_slice() {
        [v] => Ok(Vec5::repeat(*v)),
        [a, b, c, d, e] => Ok(Vec5::new(*a, *b, *c, *d, *e)),
        _ => Err(format!(
            "expected one number or five separated by commas, got {}",
            numbers.len()
        )),
    }
}

impl ControllerOverrides {
    /// Writes the given overrides into the scenario.
    pub(crate) fn apply(&self, s: &mut Scenario) {
        fn set<T: Copy>(slot: &mut T, value: Option<T>) {
            if let Some(v) = value {
                *slot = v;
            }
        }
        set(&mut s.simulation.integrator, self.integrator);
        let c = &mut s.controller;
        set(&mut c.alpha_feedforward, self.alpha_feedforward);
        set(&mut c.virtual_control, self.virtual_control);
        set(&mut c.alpha_bound, self.alpha_bound);
        set(&mut c.e2_reference, self.e2_reference);
        set(&mut c.auxiliary, self.auxiliary);
        set(&mut c.observer, self.observer);
        set(&mut c.alpha_derivative, self.alpha_derivative);
        set(&mut c.reference, self.reference);
        set(&mut c.estimator_start, self.estimator_start);
        set(&mut c.estimator_step, self.estimator_step);
    }
}

/// Exit codes: 0 success, 1 the run failed, 2 bad input (or a CPU this binary was not built
/// for), 3 a claim failed (with --check-claims), 4 an output could not be written, 5 a process
/// of `shoal fleet` died during the run (outputs written, the events in summary.json), 130 /
/// 143 interrupted by SIGINT / SIGTERM.
fn main() -> ExitCode {
    // first, before any code that may use the features the build assumed
    let missing = cpu::missing_features();
    if !missing.is_empty() {
        eprintln!("error: {}", cpu::unsupported_message(&missing));
        return ExitCode::from(2);
    }
    shoal_main()
}

#[inline(never)]
fn shoal_main() -> ExitCode {
    supervise::exit_with_parent();
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Run(args) => cmd_run(args),
        Command::Check(args) => check::cmd_check(args),
        Command::Plot(args) => plot::cmd_plot(args),
        Command::Export(args) => export::cmd_export(args),
        Command::Compare(args) => compare::cmd_compare(args),
        Command::Robustness(args) => robustness::cmd_robustness(args),
        Command::Sweep(args) => sweep::cmd_sweep(args),
        Command::Gen(GenCommand::Fleet {
            followers,
            leaders,
            seed,
            horizon,
            mean_in_degree,
            out,
        }) => cmd_gen_fleet(followers, leaders, seed, horizon, mean_in_degree, out),
        Command::Agent(args) => net::cmd_agent(args),
        Command::Plant(args) => net::cmd_plant(args),
        Command::Leaders(args) => net::cmd_leaders(args),
        Command::Router(args) => net::cmd_router(args),
        Command::Fleet(args) => net::cmd_fleet(args),
        Command::Scenario => {
            print!("{}", shoal_sim::PAPER_TOML);
            Ok(ExitCode::SUCCESS)
        }
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            let bad_input = e.chain().any(|c| {
                c.downcast_ref::<ScenarioError>().is_some()
                    || c.downcast_ref::<BadInput>().is_some()
            });
            let output = e
                .chain()
                .any(|c| c.downcast_ref::<OutputFailed>().is_some());
            let signal = e
                .chain()
                .find_map(|c| c.downcast_ref::<Interrupted>().map(|i| i.0));
            ExitCode::from(match (signal, output, bad_input) {
                (Some(sig), _, _) => interrupt::describe(sig).1,
                (None, true, _) => 4,
                (None, false, true) => 2,
                (None, false, false) => 1,
            })
        }
    }
}

/// An error in what the user gave us (exit code 2).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
struct BadInput(String);

/// A run stopped by a termination signal (exit code 128 + the signal).
#[derive(Debug, thiserror::Error)]
#[error("{1}")]
pub(crate) struct Interrupted(pub(crate) i32, pub(crate) String);

/// An output that could not be written while or after a run computed it: a full disk, a
/// permission lost (exit code 4). Not the run's fault: its partial data is kept in OUT.failed.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub(crate) struct OutputFailed(String);

/// The error of an output write that failed: what was written, the OS error, where the partial
/// data was kept.
pub(crate) fn output_failed(
    what: String,
    e: &dyn std::fmt::Display,
    kept: Option<PathBuf>,
) -> anyhow::Error {
    let note = kept.map_or(String::new(), |p| {
        format!(" (the partial data is kept in {})", p.display())
    });
    OutputFailed(format!("{what} failed: {e}{note}")).into()
}

fn cmd_gen_fleet(
    followers: usize,
    leaders: usize,
    seed: u64,
    horizon: f64,
    mean_in_degree: f64,
    out: Option<PathBuf>,
) -> Result<ExitCode> {
    if followers == 0 || leaders == 0 {
        return Err(BadInput("--followers and --leaders must be at least 1".into()).into());
    }
    let valid =
        horizon.is_finite() && horizon > 0.0 && mean_in_degree.is_finite() && mean_in_degree >= 1.0;
    if !valid {
        return Err(BadInput("--horizon must be > 0 and --mean-in-degree ≥ 1".into()).into());
    }
    let s = shoal_sim::gen::random_fleet(&shoal_sim::gen::FleetSpec {
        followers,
        leaders,
        seed,
        horizon,
        mean_in_degree,
    });
    s.validate()
        .context("the generated scenario failed validation (a bug)")?;
    let text = format!(
        "# Generated by `shoal gen fleet --followers {followers} --leaders {leaders} --seed {seed} --horizon {horizon} --mean-in-degree {mean_in_degree}`\n{}",
        s.to_toml().context("writing the generated scenario as TOML")?
    );
    match out {
        None => print!("{text}"),
        Some(p) => {
            output::write_atomic(&p, &text)?;
            eprintln!(
                "wrote {} ({} followers, {} leaders)",
                p.display(),
                followers,
                leaders
            );
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// A scenario and the text it came from (for error locations).
struct Loaded {
    scenario: Scenario,
    text: String,
    source: String,
}

fn load(file: Option<&Path>) -> Result<Loaded> {
    let (text, source) = match file {
        None => (
            shoal_sim::PAPER_TOML.to_string(),
            "embedded paper scenario".to_string(),
        ),
        Some(p) => (
            std::fs::read_to_string(p)
                .map_err(|e| BadInput(format!("cannot read scenario {}: {e}", p.display())))?,
            p.display().to_string(),
        ),
    };
    let scenario = Scenario::from_toml(&text).with_context(|| format!("in scenario {source}"))?;
    Ok(Loaded {
        scenario,
        text,
        source,
    })
}

impl Loaded {
    fn validate(&self) -> Result<Model> {
        self.scenario
            .validate()
            .map_err(|e| e.locate_in(&self.text))
            .with_context(|| format!("in scenario {}", self.source))
    }

    /// What seed `seed` of the scenario's `[sweep]` draws (`--sweep-seed`): the seeded scenario,
    /// its model, and a line saying what was drawn.
    fn seeded(&self, seed: u64) -> Result<(Scenario, Model, String)> {
        let source = &self.source;
        let spec = shoal_sim::sweep::validate_spec(&self.scenario)
            .map_err(|e| BadInput(format!("in scenario {source}: --sweep-seed: {e}")))?;
        let (seeded, model, draws) = shoal_sim::sweep::seed_scenario(&self.scenario, &spec, seed)
            .map_err(|e| BadInput(format!("in scenario {source}: {e}")))?;
        let line = format!(
            "sweep seed {seed}: start offsets up to {:.3} m, disturbance ×{:.4}, true masses ×{:.4}",
            draws.max_initial_offset, draws.disturbance_scale, draws.mass_scale
        );
        Ok((seeded, model, line))
    }
}

fn apply_overrides(s: &mut Scenario, a: &RunArgs) {
    if let Some(r) = a.record_every {
        s.simulation.record_every = r;
    }
    if let Some(h) = a.horizon {
        s.simulation.horizon = h;
    }
    a.controller.apply(s);
}

fn cmd_run(args: RunArgs) -> Result<ExitCode> {
    let mut loaded = load(args.file.as_deref())?;
    apply_overrides(&mut loaded.scenario, &args);
    let source = loaded.source.clone();
    let mut validated: Model = loaded.validate()?;
    let mut scenario = loaded.scenario.clone();
    if let Some(seed) = args.sweep_seed {
        let (seeded, v, draws) = loaded.seeded(seed)?;
        eprintln!("shoal: {draws}");
        scenario = seeded;
        validated = v;
    }
    if args.columns.is_some() && !args.outputs.no_figures {
        return Err(BadInput(
            "--columns leaves out columns the figures need: add --no-figures".into(),
        )
        .into());
    }
    let staging = output::Staging::new(&args.out).map_err(|e| BadInput(format!("{e:#}")))?;

    let sim = validated.simulation;
    eprintln!(
        "shoal: {} — {} followers, {} leaders, {} edges; {} s at dt = {} s ({} steps, {:?})",
        validated.name,
        validated.topology.followers(),
        validated.topology.leaders(),
        validated.topology.edge_count(),
        sim.horizon,
        sim.dt,
        sim.steps,
        sim.integrator,
    );
    let bar = progress_bar(
        sim.steps,
        args.outputs.quiet,
        "{bar:40} {percent:>3}% t = {msg} s  [{elapsed} < {eta}]",
    );
    let dt = sim.dt;
    let started = Instant::now();
    let csv_path = staging.path().join("timeseries.csv");
    let file = std::fs::File::create(&csv_path)
        .with_context(|| format!("creating {}", csv_path.display()))?;
    let groups = match &args.columns {
        None => default_columns(&validated),
        Some(list) => shoal_sim::recorder::ColumnGroup::parse_list(list)
            .map_err(|e| BadInput(format!("--columns: {e}")))?,
    };
    let signals = interrupt::Signals::install().context("catching SIGINT and SIGTERM")?;
    let csv = CsvSink::with_columns(BufWriter::with_capacity(1 << 20, file), &groups)
        .with_senders(validated.in_neighbour_names());
    let mut sink = interrupt::StopOnSignal::new(
        recording_sink(staging.path(), csv, &args.outputs)?,
        signals.clone(),
    );
    if args.live.live && !(args.live_speed.is_finite() && args.live_speed > 0.0) {
        return Err(BadInput(format!(
            "--live-speed {}: must be a positive number of simulated seconds per second",
            args.live_speed
        ))
        .into());
    }
    let live = start_live(&args.live, Some(args.live_speed))?;
    let result = with_live(live, &mut sink, |sink| {
        shoal_sim::run(&validated, sink, &mut |n, _| {
            bar.set_position(n);
            bar.set_message(format!("{:.1}", n as f64 * dt));
        })
    });
    bar.finish_and_clear();
    if let Some(sig) = signals.received() {
        drop(sink);
        let kept = staging.abandon_as_interrupted();
        let note = kept.map_or(String::new(), |p| {
            format!("; what was computed is kept in {}", p.display())
        });
        return Err(Interrupted(
            sig,
            format!(
                "the run of {source} was interrupted by {}{note}",
                interrupt::describe(sig).0
            ),
        )
        .into());
    }
    let metrics = match result {
        Ok(m) => m,
        Err(shoal_sim::RunError::Io(e)) => {
            drop(sink);
            let kept = staging.abandon_as_failed();
            return Err(output_failed(
                format!("writing {}", args.out.join("timeseries.csv").display()),
                &e,
                kept,
            ));
        }
        Err(e) => {
            drop(sink); // flush what was recorded before moving it aside
            let kept = staging.abandon_as_diverged();
            let note = kept.map_or(String::new(), |p| {
                format!(" (the partial data is kept in {})", p.display())
            });
            return Err(anyhow::Error::new(e).context(format!("the run of {source} stopped{note}")));
        }
    };
    let wall = started.elapsed().as_secs_f64();
    finish_outputs(
        staging,
        &scenario,
        &validated,
        &metrics,
        wall,
        &args.outputs,
        Vec::new(),
    )
}

/// The columns of `timeseries.csv` when `--columns` does not choose (see
/// [`Model::default_columns`]).
pub(crate) fn default_columns(v: &Model) -> Vec<shoal_sim::recorder::ColumnGroup> {
    v.default_columns()
}

/// A progress bar on stderr (hidden with `quiet`).
pub(crate) fn progress_bar(len: u64, quiet: bool, template: &str) -> ProgressBar {
    if quiet {
        return ProgressBar::hidden();
    }
    let style =
        ProgressStyle::with_template(template).unwrap_or_else(|_| ProgressStyle::default_bar());
    ProgressBar::new(len).with_style(style)
}

/// What to write after a run (`shoal run` and `shoal fleet`).
#[derive(clap::Args)]
pub(crate) struct OutputChoices {
    /// Write no figures, animation or report (timeseries.csv and summary.json only).
    #[arg(long)]
    pub no_figures: bool,
    /// Skip the fleet animation (fleet.gif).
    #[arg(long)]
    pub no_gif: bool,
    /// Exit with code 3 unless every claim of the scenario was evaluated and met (a claim
    /// whose window the run never reached is not evaluated, and does not count as met).
    #[arg(long)]
    pub check_claims: bool,
    /// No progress bar.
    #[arg(long, short)]
    pub quiet: bool,
    /// Also write run.mcap: the run for Foxglove's 3-D and plot panels, or rerun, at
    /// simulated time (docs/viewers.md). Needs a build with `--features mcap` (or `live`).
    #[arg(long)]
    pub mcap: bool,
}

/// The sink of `timeseries.csv` in `dir`, teed into `dir/run.mcap` with `--mcap`.
pub(crate) fn recording_sink(
    dir: &Path,
    csv: CsvSink<BufWriter<std::fs::File>>,
    choices: &OutputChoices,
) -> Result<Box<dyn shoal_sim::Sink + Send>> {
    if !choices.mcap {
        return Ok(Box::new(csv));
    }
    #[cfg(feature = "mcap")]
    {
        let path = dir.join("run.mcap");
        let sink = viewer::McapSink::create(csv, &path)
            .with_context(|| format!("creating {}", path.display()))?;
        Ok(Box::new(sink))
    }
    #[cfg(not(feature = "mcap"))]
    {
        let _ = dir;
        Err(BadInput(
            "--mcap needs a build with the `mcap` feature (Rust ≥ 1.88): cargo build --release --features mcap".into(),
        )
        .into())
    }
}

/// After a run (in-process or networked) whose `timeseries.csv` is in `staging`: prints the
/// claims, writes summary.json (with `extra` merged in), figures and report, commits the
/// output directory, and says how it went.
pub(crate) fn finish_outputs(
    staging: output::Staging,
    scenario: &Scenario,
    validated: &Model,
    metrics: &RunMetrics,
    wall: f64,
    choices: &OutputChoices,
    extra: Vec<(&str, serde_json::Value)>,
) -> Result<ExitCode> {
    let csv_path = staging.path().join("timeseries.csv");
    let rows = claims_table(validated, metrics);
    print_table(&rows);
    let summary = summary_json(scenario, metrics, &rows, wall, extra);
    let summary_path = staging.path().join("summary.json");
    let out_dir = staging.target().to_path_buf();
    let written = (|| -> Result<Option<f64>> {
        std::fs::write(&summary_path, serde_json::to_string_pretty(&summary)?)
            .with_context(|| format!("writing {}", out_dir.join("summary.json").display()))?;
        if choices.no_figures {
            return Ok(None);
        }
        let started = Instant::now();
        let mut cfg = shoal_plot::PlotConfig::from_scenario(scenario);
        cfg.gif = !choices.no_gif;
        plot::render_into(staging.path(), &csv_path, &summary, scenario, &cfg).with_context(
            || format!("writing the figures and report into {}", out_dir.display()),
        )?;
        let seconds = started.elapsed().as_secs_f64();
        let mut summary = summary.clone();
        summary["figures_seconds"] = serde_json::json!(seconds);
        std::fs::write(&summary_path, serde_json::to_string_pretty(&summary)?)
            .with_context(|| format!("writing {}", out_dir.join("summary.json").display()))?;
        Ok(Some(seconds))
    })();
    let figures_seconds = match written {
        Ok(s) => s,
        Err(e) => {
            let kept = staging.abandon_as_failed();
            let what = format!("{e}");
            let cause = e.root_cause().to_string();
            return Err(output_failed(what, &cause, kept));
        }
    };
    let out = staging.commit()?;
    let tally = ClaimTally::of(&rows);
    let figures_note = figures_seconds.map_or(String::new(), |f| format!(", figures in {f:.2} s"));
    let unevaluated = match tally.not_evaluated {
        0 => String::new(),
        n => format!(" ({n} not evaluated: their windows lie beyond the end of the run)"),
    };
    eprintln!(
        "{} of {} claims pass{unevaluated}; simulated {} s in {:.2} s wall{figures_note}; outputs in {}",
        tally.passed,
        tally.claims(),
        metrics.t_end,
        wall,
        out.display()
    );
    Ok(if !tally.all_passed() && choices.check_claims {
        ExitCode::from(3)
    } else {
        ExitCode::SUCCESS
    })
}

fn print_table(rows: &[ClaimRow]) {
    let w0 = rows
        .iter()
        .map(|r| r.quantity.chars().count())
        .max()
        .unwrap_or(8)
        .max(8);
    let w1 = rows
        .iter()
        .map(|r| r.expected.chars().count())
        .max()
        .unwrap_or(10)
        .max(10);
    let w2 = rows
        .iter()
        .map(|r| r.measured.chars().count())
        .max()
        .unwrap_or(8)
        .max(8);
    let pad = |s: &str, w: usize| format!("{s}{}", " ".repeat(w.saturating_sub(s.chars().count())));
    println!(
        "{}  {}  {}  result",
        pad("quantity", w0),
        pad("expected", w1),
        pad("measured", w2)
    );
    println!("{}", "-".repeat(w0 + w1 + w2 + 12));
    for r in rows {
        let verdict = match r.status {
            ClaimStatus::Pass => "pass",
            ClaimStatus::Fail => "FAIL",
            ClaimStatus::NotEvaluated => "not evaluated",
            ClaimStatus::Info => "info",
        };
        let note = r.note.as_ref().map_or(String::new(), |n| format!(" ({n})"));
        println!(
            "{}  {}  {}  {verdict}{note}",
            pad(&r.quantity, w0),
            pad(&r.expected, w1),
            pad(&r.measured, w2)
        );
    }
}

/// The content of summary.json, with `extra` entries (a fleet's `network`, `events`) merged in.
pub(crate) fn summary_json(
    scenario: &Scenario,
    m: &RunMetrics,
    rows: &[ClaimRow],
    wall_seconds: f64,
    extra: Vec<(&str, serde_json::Value)>,
) -> serde_json::Value {
    let mut summary = serde_json::json!({
        "shoal_version": env!("CARGO_PKG_VERSION"),
        "scenario": scenario,
        "claims": rows,
        "metrics": m,
        "wall_seconds": wall_seconds,
        "columns_doc": "see docs/outputs.md",
    });
    for (key, value) in extra {
        summary[key] = value;
    }
    summary
}
