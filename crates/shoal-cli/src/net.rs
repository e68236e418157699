//! `shoal agent`, `shoal leaders`, `shoal router` and `shoal fleet`: the fleet as one process
//! per vehicle over Zenoh (crate shoal-net).

use crate::supervise::{Processes, RestartPolicy, Spawn};
use crate::{finish_outputs, load, output, BadInput, OutputChoices};
use anyhow::{Context, Result};
use shoal_net::loopback::Layout;
use shoal_net::{ClockMode, LinkReport, NetPlan, COLLECTOR, LEADERS, ROUTER};
use shoal_net::{EventKind, Supervision};
use shoal_sim::{CsvSink, Model};
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// `shoal agent`.
#[derive(clap::Args)]
pub struct AgentArgs {
    /// Scenario file (TOML). Default: the embedded paper scenario.
    file: Option<PathBuf>,
    /// The follower this process is.
    #[arg(long)]
    vehicle: String,
    /// The fleet's network plan (TOML; see docs/network.md).
    #[arg(long)]
    net: PathBuf,
    /// Where the vehicle's state comes from: `simulated` (the agent steps its own model of the
    /// vehicle) or `external` (it reads η, ν from `measurement/<vehicle>` and publishes τ on
    /// `command/<vehicle>`: a real vehicle, `shoal plant`, another simulator).
    #[arg(long, value_enum, default_value = "simulated")]
    plant: PlantArg,
}

#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum PlantArg {
    /// The agent simulates its vehicle.
    Simulated,
    /// The vehicle's state comes from the network.
    External,
}

/// `shoal plant`.
#[derive(clap::Args)]
pub struct PlantArgs {
    /// Scenario file (TOML). Default: the embedded paper scenario.
    file: Option<PathBuf>,
    /// The follower whose vehicle this process simulates.
    #[arg(long)]
    vehicle: String,
    /// The fleet's network plan (TOML) with a participant `<vehicle>-plant`.
    #[arg(long)]
    net: PathBuf,
}

/// `shoal leaders`.
#[derive(clap::Args)]
pub struct LeadersArgs {
    /// Scenario file (TOML). Default: the embedded paper scenario.
    file: Option<PathBuf>,
    /// The fleet's network plan (TOML).
    #[arg(long)]
    net: PathBuf,
}

/// `shoal router`.
#[derive(clap::Args)]
pub struct RouterArgs {
    /// Scenario file whose followers the access-control list names.
    file: Option<PathBuf>,
    /// The fleet's network plan (TOML) with a participant `router`.
    #[arg(long)]
    net: PathBuf,
}

#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum ClockArg {
    /// Step n starts when every input of step n has arrived: equal to `shoal run`.
    LockStep,
    /// Every process ticks every dt on the wall clock on the latest messages.
    RealTime,
}

/// `shoal fleet`.
#[derive(clap::Args)]
pub struct FleetArgs {
    /// Scenario file (TOML). Default: the embedded paper scenario.
    file: Option<PathBuf>,
    /// Output directory (the same files as `shoal run`, plus links.csv).
    #[arg(long, default_value = "results")]
    out: PathBuf,
    /// Clock mode.
    #[arg(long, value_enum, default_value = "lock-step")]
    clock: ClockArg,
    /// Override the horizon (s).
    #[arg(long)]
    horizon: Option<f64>,
    /// Override the step (s); real time usually runs coarser than the paper's 1 ms.
    #[arg(long)]
    dt: Option<f64>,
    /// Real time: a message older than this (s) is stale and not used.
    #[arg(long, default_value_t = 0.05)]
    max_age: f64,
    /// Lock-step: seconds to wait for one step's inputs before failing, naming the silent.
    #[arg(long, default_value_t = 30.0)]
    timeout: f64,
    /// Real time: start a process that died again, up to N times each (after 0.5 s, then 1 s,
    /// 2 s, …); a restarted agent rejoins the running fleet. Without it the fleet goes on
    /// without the dead process. In lock-step a death stops the fleet at its last step.
    #[arg(long, value_name = "N", default_value_t = 0)]
    restart: u32,
    /// Route through a router that enforces access control (only vehicle X may publish on
    /// X's keys); without it the processes form a peer-to-peer mesh.
    #[arg(long)]
    access_control: bool,
    /// Mutual TLS on every link, with the certificates in DIR (`scripts/make-certs.sh DIR
    /// collector leaders F1 …`: ca.pem, NAME.pem, NAME.key for every process). With
    /// --access-control every process enforces the list on the certificates' names: a peer
    /// mesh, no router.
    #[arg(long, value_name = "DIR")]
    tls: Option<PathBuf>,
    /// Where the vehicles' states come from: `simulated` (each agent simulates its own) or
    /// `external` (each vehicle is a `shoal plant` process of its own, driven by its agent
    /// over the network).
    #[arg(long, value_enum, default_value = "simulated")]
    plants: PlantArg,
    /// With `--plants external`: start this shell command as each vehicle instead of `shoal
    /// plant` (your own simulator or vehicle bridge), with the environment variables
    /// SHOAL_VEHICLE (the follower), SHOAL_NET (the network plan) and SHOAL_SCENARIO (the
    /// scenario file). It must speak the measurement and command messages of docs/network.md
    /// as participant `<vehicle>-plant` (examples/python/external_plant.py does).
    #[arg(long)]
    plant_command: Option<String>,
    #[command(flatten)]
    live: crate::LiveArgs,
    #[command(flatten)]
    outputs: OutputChoices,
}

fn read_plan(path: &Path) -> Result<NetPlan> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| BadInput(format!("cannot read network plan {}: {e}", path.display())))?;
    NetPlan::from_toml(&text)
        .map_err(|e| BadInput(format!("in network plan {}: {e}", path.display())).into())
}

fn session(plan: &NetPlan, name: &str, v: &Model) -> Result<shoal_net::Session> {
    let opts = plan
        .options(name, &v.follower_names())
        .map_err(|e| BadInput(e.to_string()))?;
    opts.open()
        .with_context(|| format!("joining fleet {:?} as {name}", plan.fleet))
}

/// The columns of the link table (links.csv and the terminal).
const LINK_COLUMNS: [&str; 21] = [
    "to",
    "from",
    "accepted",
    "late",
    "stale",
    "lost",
    "malformed",
    "wrong_version",
    "oversized",
    "wrong_sender",
    "duplicate",
    "out_of_order",
    "restarts",
    "unused_steps",
    "latency_p50_us",
    "latency_p99_us",
    "model_sent",
    "model_delivered",
    "model_lost",
    "model_absent_steps",
    "model_mean_age",
];

/// A link's latency p50 and p99 in whole µs (empty when nothing was measured).
fn latency_cells(l: &LinkReport) -> (String, String) {
    match &l.latency {
        Some(x) => (format!("{:.0}", x.p50_us), format!("{:.0}", x.p99_us)),
        None => (String::new(), String::new()),
    }
}

fn link_row(l: &LinkReport) -> Vec<String> {
    let s = l.stats;
    let mut row = vec![l.to.clone(), l.from.clone()];
    row.extend(
        [
            s.accepted,
            s.late,
            s.stale,
            s.lost,
            s.malformed,
            s.wrong_version,
            s.oversized,
            s.wrong_sender,
            s.duplicate,
            s.out_of_order,
            s.restarts,
            l.unused_steps,
        ]
        .map(|x| x.to_string()),
    );
    let (p50, p99) = latency_cells(l);
    row.extend([p50, p99]);
    // what the simulated network did (empty on the ideal one)
    match &l.model {
        Some(m) => row.extend([
            m.sent.to_string(),
            m.delivered.to_string(),
            m.lost.to_string(),
            m.absent_steps.to_string(),
            if m.used_steps > 0 {
                format!("{:.4}", m.age_sum / m.used_steps as f64)
            } else {
                String::new()
            },
        ]),
        None => row.extend(std::iter::repeat(String::new()).take(5)),
    }
    row
}

fn links_csv(links: &[LinkReport]) -> String {
    let mut out = LINK_COLUMNS.join(",") + "\n";
    for l in links {
        out.push_str(&(link_row(l).join(",") + "\n"));
    }
    out
}

/// A compact table on stderr: bad = malformed + wrong version + oversized + wrong sender,
/// reordered = out of order + duplicate.
fn print_links(links: &[LinkReport]) {
    let head = [
        "to",
        "from",
        "accepted",
        "late",
        "stale",
        "lost",
        "bad",
        "restarts",
        "reordered",
        "unused",
        "p50 µs",
        "p99 µs",
    ];
    let line = |c: &[String]| {
        eprintln!(
            "{:>10} <- {:<10} {:>8} {:>6} {:>6} {:>6} {:>5} {:>8} {:>9} {:>6} {:>7} {:>7}",
            c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7], c[8], c[9], c[10], c[11]
        )
    };
    line(&head.map(String::from));
    for l in links {
        let s = l.stats;
        let (p50, p99) = latency_cells(l);
        line(&[
            l.to.clone(),
            l.from.clone(),
            s.accepted.to_string(),
            s.late.to_string(),
            s.stale.to_string(),
            s.lost.to_string(),
            (s.malformed + s.wrong_version + s.oversized + s.wrong_sender).to_string(),
            s.restarts.to_string(),
            (s.out_of_order + s.duplicate).to_string(),
            l.unused_steps.to_string(),
            p50,
            p99,
        ]);
    }
}

/// `--vehicle` must name one of the scenario's followers.
fn check_vehicle(v: &Model, vehicle: &str) -> Result<()> {
    if v.follower_names().iter().any(|f| f == vehicle) {
        return Ok(());
    }
    Err(BadInput(format!(
        "--vehicle {vehicle}: the scenario's followers are {}",
        v.follower_names().join(", ")
    ))
    .into())
}

pub fn cmd_agent(args: AgentArgs) -> Result<ExitCode> {
    let v = load(args.file.as_deref())?.validate()?;
    check_vehicle(&v, &args.vehicle)?;
    let plan = read_plan(&args.net)?;
    let s = session(&plan, &args.vehicle, &v)?;
    let vehicle = args.vehicle.clone();
    let options = shoal_net::AgentOptions {
        external_plant: args.plant == PlantArg::External,
        ..Default::default()
    };
    let report = shoal_net::run_agent_with(&v, &args.vehicle, &s, &plan, options, &mut |event| {
        eprintln!("shoal agent {vehicle}: {event}")
    })
    .with_context(|| format!("agent {}", args.vehicle))?;
    eprintln!("shoal agent {}: {} steps", args.vehicle, report.steps);
    if let Some(p) = report.plant {
        eprintln!(
            "shoal agent {}: external plant: {} ticks on a fresh measurement, τ held {}, τ zeroed {}",
            args.vehicle, p.controlled, p.held, p.zeroed
        );
    }
    print_links(&report.links);
    Ok(ExitCode::SUCCESS)
}

pub fn cmd_plant(args: PlantArgs) -> Result<ExitCode> {
    let v = load(args.file.as_deref())?.validate()?;
    check_vehicle(&v, &args.vehicle)?;
    let plan = read_plan(&args.net)?;
    let name = shoal_net::plant_name(&args.vehicle);
    let s = session(&plan, &name, &v)?;
    let report = shoal_net::run_plant(&v, &args.vehicle, &s, &plan)
        .with_context(|| format!("plant of {}", args.vehicle))?;
    eprintln!(
        "shoal plant {}: {} steps, {} with τ = 0 (no fresh command)",
        args.vehicle, report.steps, report.zero_tau_steps
    );
    print_links(&[report.link]);
    Ok(ExitCode::SUCCESS)
}

pub fn cmd_leaders(args: LeadersArgs) -> Result<ExitCode> {
    let v = load(args.file.as_deref())?.validate()?;
    let plan = read_plan(&args.net)?;
    let s = session(&plan, LEADERS, &v)?;
    let links = shoal_net::run_leaders(&v, &s, &plan).context("the leaders")?;
    print_links(&links);
    Ok(ExitCode::SUCCESS)
}

pub fn cmd_router(args: RouterArgs) -> Result<ExitCode> {
    let v = load(args.file.as_deref())?.validate()?;
    let plan = read_plan(&args.net)?;
    let _s = session(&plan, ROUTER, &v)?;
    eprintln!(
        "shoal router: fleet {:?} routing; stop with Ctrl-C",
        plan.fleet
    );
    loop {
        std::thread::park();
    }
}

/// A random password (hex of 16 bytes of the kernel's randomness).
fn password() -> Result<String> {
    use std::io::Read;
    let mut b = [0u8; 16];
    std::fs::File::open("/dev/urandom")
        .and_then(|mut f| f.read_exact(&mut b))
        .context("reading /dev/urandom for the fleet's passwords")?;
    Ok(b.iter().map(|x| format!("{x:02x}")).collect())
}

pub fn cmd_fleet(args: FleetArgs) -> Result<ExitCode> {
    let mut loaded = load(args.file.as_deref())?;
    if let Some(h) = args.horizon {
        loaded.scenario.simulation.horizon = h;
    }
    if let Some(dt) = args.dt {
        loaded.scenario.simulation.dt = dt;
    }
    let v = loaded.validate()?;
    if args.plant_command.is_some() && args.plants != PlantArg::External {
        return Err(BadInput("--plant-command needs --plants external".into()).into());
    }
    if args.max_age <= 0.0 || args.timeout <= 0.0 {
        return Err(BadInput("--max-age and --timeout must be positive".into()).into());
    }
    if args.restart > 0 && args.clock != ClockArg::RealTime {
        return Err(BadInput(
            "--restart needs --clock real-time: in lock-step every process waits on the one that died, and a death stops the fleet at its last step".into(),
        )
        .into());
    }
    let staging = output::Staging::new(&args.out).map_err(|e| BadInput(format!("{e:#}")))?;
    let followers = v.follower_names();
    let fleet_name: String = v
        .name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' {
                c
            } else {
                '_'
            }
        })
        .collect();

    // the live view first: with --live-wait the fleet's clock starts once a client is there
    let live = crate::start_live(&args.live, None)?;
    // the plan: one port per process, passwords in a private directory that goes away with us
    let secrets = tempfile::Builder::new()
        .prefix("shoal-fleet-")
        .tempdir()
        .context("creating the fleet's private directory")?;
    let scenario_path = secrets.path().join("scenario.toml");
    std::fs::write(&scenario_path, toml::to_string(&loaded.scenario)?)
        .context("writing the fleet's scenario")?;
    let mut names = vec![COLLECTOR.to_string(), LEADERS.to_string()];
    names.extend(followers.iter().cloned());
    let external = args.plants == PlantArg::External;
    if external {
        names.extend(followers.iter().map(|f| shoal_net::plant_name(f)));
    }
    let passwords = names
        .iter()
        .map(|_| password())
        .collect::<Result<Vec<_>>>()?;
    let dictionary: String = names
        .iter()
        .zip(&passwords)
        .map(|(n, p)| format!("{n}:{p}\n"))
        .collect();
    let dictionary_file = secrets.path().join("users.txt");
    std::fs::write(&dictionary_file, dictionary).context("writing the fleet's passwords")?;
    let clock = match args.clock {
        ClockArg::LockStep => ClockMode::LockStep {
            timeout: args.timeout,
        },
        // processes start within a second or two; t = 0 is set a little after that
        ClockArg::RealTime => ClockMode::RealTime {
            start_unix: shoal_net::unix_now() + 3.0 + 0.1 * followers.len() as f64,
            max_age: args.max_age,
        },
    };
    let layout = if args.access_control && args.tls.is_none() {
        Layout::Router
    } else {
        Layout::Mesh
    };
    if let Some(dir) = &args.tls {
        // every process's files, before any process starts
        let mut missing: Vec<String> = std::iter::once("ca.pem".to_string())
            .chain(
                names
                    .iter()
                    .flat_map(|n| [format!("{n}.pem"), format!("{n}.key")]),
            )
            .filter(|f| !dir.join(f).is_file())
            .collect();
        if !missing.is_empty() {
            missing.truncate(6);
            return Err(BadInput(format!(
                "--tls {}: missing {} (make them with scripts/make-certs.sh {} {})",
                dir.display(),
                missing.join(", "),
                dir.display(),
                names.join(" ")
            ))
            .into());
        }
        if args.clock == ClockArg::LockStep {
            eprintln!(
                "shoal fleet: warning: Zenoh's TLS links can close under lock-step traffic, which stalls the fleet (docs/network.md, \"Access control\"); real time recovers"
            );
        }
    }
    let tls_dir = match &args.tls {
        Some(dir) => Some(
            dir.canonicalize()
                .with_context(|| format!("--tls {}", dir.display()))?,
        ),
        None => None,
    };
    let plan = NetPlan::loopback(
        &fleet_name,
        &names,
        Some(&passwords),
        Some(dictionary_file),
        clock,
        layout,
        args.access_control,
    )
    .context("finding free loopback ports")?;
    let plan = match tls_dir {
        Some(dir) => plan.with_tls(dir),
        None => plan,
    };
    let plan_path = secrets.path().join("net.toml");
    std::fs::write(&plan_path, plan.to_toml()?).context("writing the network plan")?;

    eprintln!(
        "shoal fleet: {} — {} agent processes{} + leaders, {} over Zenoh ({}), {} s at dt = {} s",
        v.name,
        followers.len(),
        if external {
            " driving as many plant processes"
        } else {
            ""
        },
        match args.clock {
            ClockArg::LockStep => "lock-step",
            ClockArg::RealTime => "real time",
        },
        match (args.access_control, args.tls.is_some()) {
            (true, false) => "through a router enforcing access control",
            (true, true) =>
                "peer-to-peer mesh over mutual TLS, every process enforcing access control",
            (false, true) => "peer-to-peer mesh over mutual TLS on loopback",
            (false, false) => "peer-to-peer mesh on loopback",
        },
        v.simulation.horizon,
        v.simulation.dt,
    );
    let _router = plan
        .participants
        .contains_key(ROUTER)
        .then(|| session(&plan, ROUTER, &v))
        .transpose()?;
    let collector = session(&plan, COLLECTOR, &v)?;
    let exe = std::env::current_exe().context("finding the shoal executable")?;
    let start_unix = match clock {
        ClockMode::RealTime { start_unix, .. } => Some(start_unix),
        ClockMode::LockStep { .. } => None,
    };
    let supervision = Supervision::new(&followers, start_unix);
    let signals = crate::interrupt::Signals::install().context("catching SIGINT and SIGTERM")?;
    let processes = Processes::new();
    // every process's stderr goes to a log of its own, shown if it fails
    let spawn = |name: &str, program: &Path, args: Vec<std::ffi::OsString>| Spawn {
        name: name.to_string(),
        program: program.to_path_buf(),
        args,
        envs: Vec::new(),
        log: secrets.path().join(format!("{name}.log")),
    };
    let shoal = |name: &str, extra: &[&str]| {
        let mut args: Vec<std::ffi::OsString> = extra.iter().map(Into::into).collect();
        args.extend([
            scenario_path.clone().into_os_string(),
            "--net".into(),
            plan_path.clone().into_os_string(),
        ]);
        spawn(name, &exe, args)
    };
    let start = |s: Spawn| {
        let name = s.name.clone();
        processes
            .start(s, &supervision)
            .with_context(|| format!("starting the process of {name}"))
    };
    start(shoal(LEADERS, &["leaders"]))?;
    for f in &followers {
        if external {
            let plant = shoal_net::plant_name(f);
            let s = match &args.plant_command {
                Some(command) => {
                    let mut s = spawn(&plant, Path::new("sh"), vec!["-c".into(), command.into()]);
                    s.envs = vec![
                        ("SHOAL_VEHICLE".into(), f.into()),
                        ("SHOAL_NET".into(), plan_path.clone().into_os_string()),
                        (
                            "SHOAL_SCENARIO".into(),
                            scenario_path.clone().into_os_string(),
                        ),
                    ];
                    s
                }
                None => shoal(&plant, &["plant", "--vehicle", f]),
            };
            start(s)?;
            start(shoal(f, &["agent", "--vehicle", f, "--plant", "external"]))?;
        } else {
            start(shoal(f, &["agent", "--vehicle", f]))?;
        }
    }

    let bar = crate::progress_bar(
        v.simulation.steps,
        args.outputs.quiet,
        "{bar:40} {percent:>3}% step {pos}/{len}  [{elapsed} < {eta}]",
    );
    let started = Instant::now();
    let csv_path = staging.path().join("timeseries.csv");
    let file = std::fs::File::create(&csv_path)
        .with_context(|| format!("creating {}", csv_path.display()))?;
    let csv = CsvSink::with_columns(
        BufWriter::with_capacity(1 << 20, file),
        &crate::default_columns(&v),
    )
    .with_senders(v.in_neighbour_names());
    let mut sink = crate::recording_sink(staging.path(), csv, &args.outputs)?;
    let policy = RestartPolicy {
        max: args.restart,
        backoff: Duration::from_millis(500),
        until_unix: start_unix.map(|s| s + v.simulation.horizon),
    };
    let done = AtomicBool::new(false);
    let result = std::thread::scope(|scope| {
        let watcher = scope.spawn(|| processes.supervise(&supervision, policy, &signals, &done));
        let result = crate::with_live(live, &mut sink, |sink| {
            shoal_net::run_collector_supervised(
                &v,
                &collector,
                &plan,
                sink,
                &mut |n, _| bar.set_position(n),
                &supervision,
            )
        });
        done.store(true, Ordering::SeqCst);
        let _ = watcher.join();
        result
    });
    bar.finish_and_clear();
    drop(sink);
    let interrupted = signals.received();
    let stopped_early = match &result {
        Ok((_, report)) => report.stopped.is_some(),
        Err(_) => true,
    };
    if stopped_early || interrupted.is_some() {
        processes.terminate_all();
    } else {
        processes.wait_all(Duration::from_secs(15), &supervision);
    }
    let (metrics, report) = match result {
        Ok(r) => r,
        Err(shoal_net::NodeError::Io(e)) => {
            let kept = staging.abandon_as_failed();
            return Err(crate::output_failed(
                format!("writing {}", args.out.join("timeseries.csv").display()),
                &e,
                kept,
            ));
        }
        Err(e) => {
            let mut notes = String::new();
            for event in supervision.events() {
                if event.event == EventKind::Died {
                    notes.push_str(&format!(
                        "\n{} exited with {}:\n{}",
                        event.process,
                        event.detail,
                        processes.tail(&event.process)
                    ));
                }
            }
            return Err(anyhow::Error::new(e).context(format!("the fleet stopped{notes}")));
        }
    };
    if let Some(sig) = interrupted {
        let why = format!("interrupted by {}", crate::interrupt::describe(sig).0);
        supervision.log(COLLECTOR, EventKind::Stopped, why);
    }
    if let Some(why) = &report.stopped {
        if interrupted.is_none() {
            supervision.log(COLLECTOR, EventKind::Stopped, why.clone());
            eprintln!(
                "shoal fleet: the run stopped at t = {} s: {why}",
                metrics.t_end
            );
        }
    }
    let wall = started.elapsed().as_secs_f64();
    print_links(&report.links);
    output::write_atomic(&staging.path().join("links.csv"), links_csv(&report.links))?;
    let events = supervision.events();
    let died = supervision.died();
    let network = serde_json::json!({
        "clock": match args.clock { ClockArg::LockStep => "lock_step", ClockArg::RealTime => "real_time" },
        "access_control": args.access_control,
        "tls": args.tls.is_some(),
        "processes": followers.len() * if external { 2 } else { 1 } + 1,
        "plants": if external { "external" } else { "simulated" },
        "steps_per_second": (metrics.steps) as f64 / wall,
        "complete": died.is_empty() && report.stopped.is_none(),
        "report": report,
    });
    let extra = vec![
        ("network", network),
        ("events", serde_json::to_value(&events)?),
    ];
    if let Some(sig) = interrupted {
        // what was computed, with its summary, under OUT.interrupted
        let rows = shoal_sim::metrics::claims_table(&v, &metrics);
        let summary = crate::summary_json(&loaded.scenario, &metrics, &rows, wall, extra);
        output::write_atomic(
            &staging.path().join("summary.json"),
            serde_json::to_string_pretty(&summary)?,
        )?;
        let kept = staging.abandon_as_interrupted();
        let note = kept.map_or(String::new(), |p| {
            format!("; what was computed is kept in {}", p.display())
        });
        return Err(crate::Interrupted(
            sig,
            format!(
                "the fleet was interrupted by {} at t = {} s{note}",
                crate::interrupt::describe(sig).0,
                metrics.t_end
            ),
        )
        .into());
    }
    let code = finish_outputs(
        staging,
        &loaded.scenario,
        &v,
        &metrics,
        wall,
        &args.outputs,
        extra,
    )?;
    if !died.is_empty() || report.stopped.is_some() {
        eprintln!(
            "shoal fleet: the run is incomplete{}{}; the events are in summary.json",
            if died.is_empty() {
                String::new()
            } else {
                format!(": {} died", died.join(", "))
            },
            report.stopped.as_ref().map_or(String::new(), |_| format!(
                ", it stopped at t = {} s",
                metrics.t_end
            )),
        );
        return Ok(ExitCode::from(5));
    }
    Ok(code)
}
