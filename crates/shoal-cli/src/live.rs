//! The live view: a run served to Foxglove over its WebSocket protocol while it runs.
//!
//! Topics (docs/outputs.md, "Live view"):
//! - `/scene` (`foxglove.SceneUpdate`, frame `ned`): every follower as an arrow along its body
//!   x-axis (blue inside the leaders' hull, orange outside) with its name, its desired point η_d
//!   as a small translucent sphere, every leader as a grey sphere, and the segments between every
//!   pair of leaders (for up to four leaders in 3-D these are the edges of their hull);
//! - `/tf` (`foxglove.FrameTransform`): `world` → `ned`, a half turn about x, so that the 3-D
//!   panel shows depth downwards with its display frame `world`;
//! - `/followers/<NAME>` (JSON): simulated time, ‖E_c‖, ‖E_e‖, the hull distance, τ applied,
//!   τ commanded and the saturated channels — for Plot panels (`/followers/F1.ec_norm`).
//!
//! Frames are thinned to at most [`SCENE_HZ`] scenes and [`PLOT_HZ`] plot samples per wall-clock
//! second, whatever the recording rate; with `speed` a run is paced so that simulated time
//! passes `speed` times as fast as the wall clock.

use foxglove::messages::{
    line_primitive, ArrowPrimitive, Color, FrameTransform, LinePrimitive, Point3, Pose, Quaternion,
    SceneEntity, SceneUpdate, SpherePrimitive, TextPrimitive, Vector3,
};
use foxglove::websocket::ServerListener;
use foxglove::{Channel, Context, RawChannel, Schema, WebSocketServerHandle};
use shoal_sim::recorder::{Recorded, Sink};
use std::io;
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

/// Scenes per wall-clock second, at most.
pub const SCENE_HZ: f64 = 30.0;
/// Plot samples per follower and wall-clock second, at most.
pub const PLOT_HZ: f64 = 200.0;

/// How to serve.
#[derive(Debug, Clone)]
pub struct LiveOptions {
    /// Address to listen on.
    pub host: String,
    /// Port (0: any free one, printed).
    pub port: u16,
    /// Simulated seconds per wall-clock second; `None`: as fast as steps come.
    pub speed: Option<f64>,
}

/// Notes the first client.
#[derive(Default)]
struct FirstClient {
    seen: Mutex<bool>,
    wake: Condvar,
}

impl ServerListener for FirstClient {
    fn on_client_connect(&self) {
        if let Ok(mut seen) = self.seen.lock() {
            *seen = true;
            self.wake.notify_all();
        }
    }
}

/// The Foxglove server of one run.
pub struct LiveView {
    options: LiveOptions,
    server: Option<WebSocketServerHandle>,
    context: Arc<Context>,
    first_client: Arc<FirstClient>,
    scene: Option<Channel<SceneUpdate>>,
    tf: Option<Channel<FrameTransform>>,
    plots: Vec<Arc<RawChannel>>,
    followers: Vec<String>,
    leaders: Vec<String>,
    /// Wall clock and simulated time of the first recorded step (for pacing).
    origin: Option<(Instant, f64)>,
    last_scene: Option<Instant>,
    last_plot: Option<Instant>,
}

/// Why the live view could not start.
#[derive(Debug, thiserror::Error)]
#[error("the live view cannot listen on {host}:{port}: {reason}")]
pub struct LiveError {
    host: String,
    port: u16,
    reason: String,
}

impl LiveView {
    /// Starts the server (channels come with the first step's names).
    pub fn start(options: LiveOptions) -> Result<Self, LiveError> {
        let context = Context::new();
        let first_client = Arc::new(FirstClient::default());
        let server = context
            .websocket_server()
            .name("shoal")
            .bind(options.host.clone(), options.port)
            .listener(first_client.clone())
            .start_blocking()
            .map_err(|e| LiveError {
                host: options.host.clone(),
                port: options.port,
                reason: e.to_string(),
            })?;
        Ok(LiveView {
            options,
            server: Some(server),
            context,
            first_client,
            scene: None,
            tf: None,
            plots: Vec::new(),
            followers: Vec::new(),
            leaders: Vec::new(),
            origin: None,
            last_scene: None,
            last_plot: None,
        })
    }

    /// The address a client connects to.
    pub fn url(&self) -> String {
        let port = self.server.as_ref().map_or(self.options.port, |s| s.port());
        format!("ws://{}:{port}", self.options.host)
    }

    /// Returns once a client has connected.
    pub fn wait_for_client(&self) -> io::Result<()> {
        let mut seen = self.first_client.seen.lock().map_err(poisoned)?;
        while !*seen {
            seen = self.first_client.wake.wait(seen).map_err(poisoned)?;
        }
        Ok(())
    }

    /// Advertises the channels of a fleet.
    pub fn begin(&mut self, followers: &[String], leaders: &[String]) -> io::Result<()> {
        self.followers = followers.to_vec();
        self.leaders = leaders.to_vec();
        let ctx = &self.context;
        self.scene = Some(ctx.channel_builder("/scene").build::<SceneUpdate>());
        self.tf = Some(ctx.channel_builder("/tf").build::<FrameTransform>());
        self.plots = followers
            .iter()
            .map(|name| {
                ctx.channel_builder(format!("/followers/{name}"))
                    .message_encoding("json")
                    .schema(Schema::new(
                        "shoal.Follower",
                        "jsonschema",
                        FOLLOWER_SCHEMA.as_bytes(),
                    ))
                    .build_raw()
                    .map_err(|e| io::Error::other(format!("live view channel for {name}: {e}")))
            })
            .collect::<io::Result<_>>()?;
        Ok(())
    }

    /// One recorded step: paced, thinned and logged.
    pub fn record(&mut self, step: &Recorded) {
        let now = Instant::now();
        let (wall0, t0) = *self.origin.get_or_insert((now, step.t));
        if let Some(speed) = self.options.speed {
            let due = wall0 + Duration::from_secs_f64(((step.t - t0) / speed).max(0.0));
            if let Some(wait) = due.checked_duration_since(now) {
                std::thread::sleep(wait);
            }
        }
        let now = Instant::now();
        if due_again(&mut self.last_plot, now, PLOT_HZ) {
            self.log_plots(step);
        }
        if due_again(&mut self.last_scene, now, SCENE_HZ) {
            self.log_scene(step);
        }
    }

    fn log_plots(&self, step: &Recorded) {
        for (k, (f, channel)) in step.followers.iter().zip(&self.plots).enumerate() {
            // a follower whose data is missing sends nothing
            if !channel.has_sinks() || step.is_absent(k) {
                continue;
            }
            let v = &f.vehicle;
            let channels = |x: &shoal_core::Vec5| serde_json::json!({"u": x[0], "v": x[1], "w": x[2], "q": x[3], "r": x[4]});
            let msg = serde_json::json!({
                "t": step.t,
                "ec_norm": f.ec.norm(),
                "ee_norm": f.ee.norm(),
                "hull_distance": step.hull_distance.get(k).copied().unwrap_or(f64::NAN),
                "tau": channels(&v.tau_applied),
                "tau_cmd": channels(&v.tau_cmd),
                "saturated": v.saturated.iter().filter(|s| **s).count(),
            });
            channel.log(msg.to_string().as_bytes());
        }
    }

    fn log_scene(&self, step: &Recorded) {
        let (Some(scene), Some(tf)) = (&self.scene, &self.tf) else {
            return;
        };
        if tf.has_sinks() {
            tf.log(&FrameTransform {
                timestamp: None,
                parent_frame_id: "world".into(),
                child_frame_id: "ned".into(),
                translation: Some(Vector3 {
                    x: 0.0,
                    y: 0.0,
                    z: 0.0,
                }),
                rotation: Some(Quaternion {
                    x: 1.0,
                    y: 0.0,
                    z: 0.0,
                    w: 0.0,
                }),
            });
        }
        if scene.has_sinks() {
            scene.log(&scene_of(step, &self.followers, &self.leaders));
        }
    }

    /// Stops serving.
    pub fn stop(&mut self) {
        if let Some(server) = self.server.take() {
            server.stop().wait_blocking();
        }
    }
}

impl Drop for LiveView {
    fn drop(&mut self) {
        self.stop();
    }
}

fn poisoned<T>(_: T) -> io::Error {
    io::Error::other("the live view's listener panicked")
}

/// True (and notes `now`) when at least 1/`hz` s passed since the last time.
fn due_again(last: &mut Option<Instant>, now: Instant, hz: f64) -> bool {
    let due = last.map_or(true, |l| now.duration_since(l).as_secs_f64() >= 1.0 / hz);
    if due {
        *last = Some(now);
    }
    due
}

const FOLLOWER_SCHEMA: &str = r#"{
  "type": "object",
  "properties": {
    "t": {"type": "number", "description": "simulated time (s)"},
    "ec_norm": {"type": "number", "description": "containment error ‖E_c‖"},
    "ee_norm": {"type": "number", "description": "estimation error ‖E_e‖"},
    "hull_distance": {"type": "number", "description": "distance to the leaders' hull (m)"},
    "tau": {"type": "object", "properties": {"u": {"type": "number"}, "v": {"type": "number"}, "w": {"type": "number"}, "q": {"type": "number"}, "r": {"type": "number"}}},
    "tau_cmd": {"type": "object", "properties": {"u": {"type": "number"}, "v": {"type": "number"}, "w": {"type": "number"}, "q": {"type": "number"}, "r": {"type": "number"}}},
    "saturated": {"type": "integer", "description": "channels at their bound"}
  }
}"#;

fn vec3(x: f64, y: f64, z: f64) -> Vector3 {
    Vector3 { x, y, z }
}

fn color(r: f64, g: f64, b: f64, a: f64) -> Color {
    Color { r, g, b, a }
}

/// The orientation of a body whose x-axis points at heading ψ and pitch θ (no roll), NED.
fn attitude(theta: f64, psi: f64) -> Quaternion {
    let (sp, cp) = (theta / 2.0).sin_cos();
    let (sy, cy) = (psi / 2.0).sin_cos();
    Quaternion {
        x: -sp * sy,
        y: sp * cy,
        z: cp * sy,
        w: cp * cy,
    }
}

fn pose(x: f64, y: f64, z: f64, orientation: Quaternion) -> Pose {
    Pose {
        position: Some(vec3(x, y, z)),
        orientation: Some(orientation),
    }
}

const LEVEL: Quaternion = Quaternion {
    x: 0.0,
    y: 0.0,
    z: 0.0,
    w: 1.0,
};

/// The scene of one step.
pub fn scene_of(step: &Recorded, followers: &[String], leaders: &[String]) -> SceneUpdate {
    let mut entities = Vec::with_capacity(followers.len() + leaders.len() + 1);
    for (k, (f, name)) in step.followers.iter().zip(followers).enumerate() {
        if step.is_absent(k) {
            continue; // its data is missing: not drawn
        }
        let eta = &f.vehicle.eta_earth;
        let inside = step.hull_distance.get(k).is_some_and(|d| *d <= 1e-3);
        let hue = if inside {
            color(0.2, 0.45, 0.95, 1.0)
        } else {
            color(0.95, 0.55, 0.1, 1.0)
        };
        let d = &f.eta_desired;
        entities.push(SceneEntity {
            frame_id: "ned".into(),
            id: name.clone(),
            arrows: vec![ArrowPrimitive {
                pose: Some(pose(eta[0], eta[1], eta[2], attitude(eta[3], eta[4]))),
                shaft_length: 1.2,
                shaft_diameter: 0.3,
                head_length: 0.6,
                head_diameter: 0.6,
                color: Some(hue),
            }],
            spheres: vec![SpherePrimitive {
                pose: Some(pose(d[0], d[1], d[2], LEVEL)),
                size: Some(vec3(0.35, 0.35, 0.35)),
                color: Some(Color { a: 0.4, ..hue }),
            }],
            texts: vec![TextPrimitive {
                pose: Some(pose(eta[0], eta[1], eta[2] - 1.0, LEVEL)),
                billboard: true,
                font_size: 14.0,
                scale_invariant: true,
                color: Some(color(1.0, 1.0, 1.0, 1.0)),
                text: name.clone(),
            }],
            ..Default::default()
        });
    }
    let mut points = Vec::new();
    let position = |phi: &shoal_core::Vec5| Point3 {
        x: phi[0],
        y: phi[1],
        z: phi[2],
    };
    for (i, a) in step.leaders.iter().enumerate() {
        for b in &step.leaders[i + 1..] {
            points.push(position(&a.phi));
            points.push(position(&b.phi));
        }
    }
    entities.push(SceneEntity {
        frame_id: "ned".into(),
        id: "leaders".into(),
        spheres: step
            .leaders
            .iter()
            .map(|l| SpherePrimitive {
                pose: Some(pose(l.phi[0], l.phi[1], l.phi[2], LEVEL)),
                size: Some(vec3(0.8, 0.8, 0.8)),
                color: Some(color(0.7, 0.7, 0.7, 1.0)),
            })
            .collect(),
        lines: vec![LinePrimitive {
            r#type: line_primitive::Type::LineList as i32,
            pose: Some(pose(0.0, 0.0, 0.0, LEVEL)),
            thickness: 2.0,
            scale_invariant: true,
            points,
            color: Some(color(0.7, 0.7, 0.7, 0.6)),
            ..Default::default()
        }],
        texts: step
            .leaders
            .iter()
            .zip(leaders)
            .map(|(l, name)| TextPrimitive {
                pose: Some(pose(l.phi[0], l.phi[1], l.phi[2] - 1.0, LEVEL)),
                billboard: true,
                font_size: 12.0,
                scale_invariant: true,
                color: Some(color(0.8, 0.8, 0.8, 1.0)),
                text: name.clone(),
            })
            .collect(),
        ..Default::default()
    });
    SceneUpdate {
        deletions: Vec::new(),
        entities,
    }
}

/// A [`Sink`] that records into `inner` and serves every step live.
pub struct LiveSink<'a, S: Sink + ?Sized> {
    inner: &'a mut S,
    live: LiveView,
}

impl<'a, S: Sink + ?Sized> LiveSink<'a, S> {
    /// Tees `inner`'s steps to `live`.
    pub fn new(inner: &'a mut S, live: LiveView) -> Self {
        LiveSink { inner, live }
    }
}

impl<S: Sink + ?Sized> Sink for LiveSink<'_, S> {
    fn begin(&mut self, followers: &[String], leaders: &[String]) -> io::Result<()> {
        self.inner.begin(followers, leaders)?;
        self.live.begin(followers, leaders)
    }

    fn record(&mut self, step: &Recorded) -> io::Result<()> {
        self.inner.record(step)?;
        self.live.record(step);
        Ok(())
    }

    fn finish(&mut self) -> io::Result<()> {
        self.live.stop();
        self.inner.finish()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The attitude quaternion turns the body x-axis onto the direction of heading ψ and
    /// pitch θ in NED (x north, y east, z down: a positive pitch points the nose up, −z).
    #[test]
    fn attitude_points_the_body_x_axis_along_heading_and_pitch() {
        for (theta, psi) in [(0.0, 0.0), (0.3, 0.0), (0.0, 1.2), (-0.4, 2.5), (0.7, -2.0)] {
            let q = attitude(theta, psi);
            let norm = (q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w).sqrt();
            assert!((norm - 1.0).abs() < 1e-12);
            // rotate (1, 0, 0): first column of the rotation matrix
            let x = 1.0 - 2.0 * (q.y * q.y + q.z * q.z);
            let y = 2.0 * (q.x * q.y + q.w * q.z);
            let z = 2.0 * (q.x * q.z - q.w * q.y);
            let want = [
                theta.cos() * psi.cos(),
                theta.cos() * psi.sin(),
                -theta.sin(),
            ];
            for (got, want) in [x, y, z].iter().zip(want) {
                assert!(
                    (got - want).abs() < 1e-12,
                    "θ {theta} ψ {psi}: {got} vs {want}"
                );
            }
        }
    }

    #[test]
    fn thinning_lets_through_one_frame_per_period() {
        let start = Instant::now();
        let mut last = None;
        let hits = (0..100)
            .filter(|k| {
                let now = start + Duration::from_millis(*k as u64 * 5);
                due_again(&mut last, now, 20.0)
            })
            .count();
        // 100 frames 5 ms apart over 0.5 s at 20 Hz: one every 50 ms
        assert_eq!(hits, 10);
    }
}
