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

use crate::viewer::{follower_channels, scene_of, world_to_ned, Numbers};
use foxglove::messages::{FrameTransform, SceneUpdate};
use foxglove::websocket::ServerListener;
use foxglove::{Channel, Context, RawChannel, WebSocketServerHandle};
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
        self.plots = follower_channels(ctx, followers)?;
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
        for (k, channel) in self.plots.iter().enumerate().take(step.followers.len()) {
            // a follower whose data is missing sends nothing
            if !channel.has_sinks() || step.is_absent(k) {
                continue;
            }
            let msg = Numbers::of(step, k).json(step.t);
            channel.log(msg.to_string().as_bytes());
        }
    }

    fn log_scene(&self, step: &Recorded) {
        let (Some(scene), Some(tf)) = (&self.scene, &self.tf) else {
            return;
        };
        if tf.has_sinks() {
            tf.log(&world_to_ned(None));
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
