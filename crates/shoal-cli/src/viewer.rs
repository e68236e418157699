//! What a run looks like to a viewer (Foxglove, or rerun, which reads MCAP): the messages of
//! the live view and of `run.mcap`, built from a recorded step with Foxglove's well-known
//! schemas, and the sink that writes `run.mcap`.
//!
//! Topics (docs/viewers.md):
//! - `/scene` (`foxglove.SceneUpdate`, frame `ned`): every follower as an arrow along its body
//!   x-axis (blue inside the leaders' hull, orange outside) with its name, its trail (in
//!   `run.mcap`) and its desired point η_d as a small translucent sphere; every leader as a grey
//!   sphere, the segments between every pair of leaders, and for three or four leaders their
//!   convex hull as a translucent mesh;
//! - `/tf` (`foxglove.FrameTransforms`): `world` → `ned`, a half turn about x, so that the 3-D
//!   panel shows depth downwards with its display frame `world`; in `run.mcap` also `ned` →
//!   each follower, at its position and attitude;
//! - `/followers/<NAME>` (JSON): simulated time, ‖E_c‖, ‖E_e‖, the hull distance, τ applied,
//!   τ commanded and the saturated channels — for Plot panels (`/followers/F1.ec_norm`).
//!
//! Time stamps are simulated time (t = 0 is the Unix epoch).

use foxglove::messages::{
    line_primitive, ArrowPrimitive, Color, FrameTransform, FrameTransforms, LinePrimitive, Point3,
    Pose, Quaternion, SceneEntity, SceneUpdate, SpherePrimitive, TextPrimitive, Timestamp,
    TriangleListPrimitive, Vector3,
};
use foxglove::{Channel, Context, McapWriter, McapWriterHandle, RawChannel, Schema};
use shoal_sim::recorder::{Recorded, Sink};
use std::collections::VecDeque;
use std::fs::File;
use std::io::{self, BufWriter};
use std::path::Path;
use std::sync::Arc;

/// Simulated time t (s) as a time stamp.
pub(crate) fn timestamp(t: f64) -> Timestamp {
    let ns = (t.max(0.0) * 1e9).round() as u64;
    Timestamp::new((ns / 1_000_000_000) as u32, (ns % 1_000_000_000) as u32)
}

/// Simulated time t (s) in ns, the log time of a message.
fn log_time(t: f64) -> u64 {
    (t.max(0.0) * 1e9).round() as u64
}

/// `world` → `ned`: a half turn about x (NED has z down).
pub(crate) fn world_to_ned(t: Option<f64>) -> FrameTransform {
    FrameTransform {
        timestamp: t.map(timestamp),
        parent_frame_id: "world".into(),
        child_frame_id: "ned".into(),
        translation: Some(vec3(0.0, 0.0, 0.0)),
        rotation: Some(Quaternion {
            x: 1.0,
            y: 0.0,
            z: 0.0,
            w: 0.0,
        }),
    }
}

/// The channels `/followers/<NAME>` of JSON records, one per follower.
pub(crate) fn follower_channels(
    ctx: &Arc<Context>,
    followers: &[String],
) -> io::Result<Vec<Arc<RawChannel>>> {
    followers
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
                .map_err(|e| io::Error::other(format!("the channel of {name}: {e}")))
        })
        .collect()
}

/// A follower's numbers at one step, for plots (the schema is [`FOLLOWER_SCHEMA`]).
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Numbers {
    pub ec_norm: f64,
    pub ee_norm: f64,
    pub hull_distance: f64,
    pub tau: shoal_core::Vec5,
    pub tau_cmd: shoal_core::Vec5,
    /// Channels at their bound.
    pub saturated: usize,
}

impl Numbers {
    /// Follower k's at a recorded step.
    pub fn of(step: &Recorded, k: usize) -> Self {
        let f = &step.followers[k];
        Numbers {
            ec_norm: f.ec.norm(),
            ee_norm: f.ee.norm(),
            hull_distance: step.hull_distance.get(k).copied().unwrap_or(f64::NAN),
            tau: f.vehicle.tau_applied,
            tau_cmd: f.vehicle.tau_cmd,
            saturated: f.vehicle.saturated.iter().filter(|s| **s).count(),
        }
    }

    /// As JSON at time t.
    pub fn json(&self, t: f64) -> serde_json::Value {
        let channels = |x: &shoal_core::Vec5| serde_json::json!({"u": x[0], "v": x[1], "w": x[2], "q": x[3], "r": x[4]});
        serde_json::json!({
            // rounded to the nanosecond, as timeseries.csv writes it
            "t": (t * 1e9).round() / 1e9,
            "ec_norm": self.ec_norm,
            "ee_norm": self.ee_norm,
            "hull_distance": self.hull_distance,
            "tau": channels(&self.tau),
            "tau_cmd": channels(&self.tau_cmd),
            "saturated": self.saturated,
        })
    }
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

/// The scene of one step: every follower, its desired point, the leaders and, for up to four
/// leaders, their convex hull as a translucent mesh.
pub fn scene_of(step: &Recorded, followers: &[String], leaders: &[String]) -> SceneUpdate {
    let stamp = Some(timestamp(step.t));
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
            timestamp: stamp,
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
    // four points or fewer: every triple is a face of their hull (a tetrahedron, a triangle)
    let m = step.leaders.len();
    let mut faces = Vec::new();
    if (3..=4).contains(&m) {
        for i in 0..m {
            for j in i + 1..m {
                for k in j + 1..m {
                    for l in [i, j, k] {
                        faces.push(position(&step.leaders[l].phi));
                    }
                }
            }
        }
    }
    entities.push(SceneEntity {
        timestamp: stamp,
        frame_id: "ned".into(),
        id: "leaders".into(),
        triangles: if faces.is_empty() {
            Vec::new()
        } else {
            vec![TriangleListPrimitive {
                pose: Some(pose(0.0, 0.0, 0.0, LEVEL)),
                points: faces,
                color: Some(color(0.55, 0.7, 0.95, 0.15)),
                ..Default::default()
            }]
        },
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

/// Each follower's trail (its recent positions, oldest first) as entities `NAME trail` of
/// their own, which a viewer keeps until the next trail update replaces them.
fn trails_of(t: f64, followers: &[String], trails: &[VecDeque<Point3>]) -> SceneUpdate {
    let entities = followers
        .iter()
        .zip(trails)
        .enumerate()
        .filter(|(_, (_, trail))| trail.len() >= 2)
        .map(|(k, (name, trail))| SceneEntity {
            timestamp: Some(timestamp(t)),
            frame_id: "ned".into(),
            id: format!("{name} trail"),
            lines: vec![LinePrimitive {
                r#type: line_primitive::Type::LineStrip as i32,
                pose: Some(pose(0.0, 0.0, 0.0, LEVEL)),
                thickness: 1.5,
                scale_invariant: true,
                points: trail.iter().cloned().collect(),
                color: Some(trail_color(k)),
                ..Default::default()
            }],
            ..Default::default()
        })
        .collect();
    SceneUpdate {
        deletions: Vec::new(),
        entities,
    }
}

/// A follower's trail colour (distinct hues, translucent).
fn trail_color(k: usize) -> Color {
    let h = (k as f64 * 0.618_033_988_75).fract() * 6.0;
    let x = 1.0 - (h % 2.0 - 1.0).abs();
    let (r, g, b) = match h as u32 {
        0 => (1.0, x, 0.0),
        1 => (x, 1.0, 0.0),
        2 => (0.0, 1.0, x),
        3 => (0.0, x, 1.0),
        4 => (x, 0.0, 1.0),
        _ => (1.0, 0.0, x),
    };
    color(r, g, b, 0.6)
}

/// Positions kept in a follower's trail: one every [`TRAIL_EVERY`] recorded steps (1 s at the
/// default 10 Hz), the trail sent again with each; two minutes of trail at 10 Hz.
const TRAIL_POINTS: usize = 120;
const TRAIL_EVERY: u64 = 10;

/// A [`Sink`] that records into `inner` and writes every recorded step into an MCAP file
/// (`run.mcap`) with the topics above, at simulated time.
pub struct McapSink<S> {
    inner: S,
    writer: Option<McapWriterHandle<BufWriter<File>>>,
    context: Arc<Context>,
    scene: Option<Channel<SceneUpdate>>,
    tf: Option<Channel<FrameTransforms>>,
    plots: Vec<Arc<RawChannel>>,
    followers: Vec<String>,
    leaders: Vec<String>,
    trails: Vec<VecDeque<Point3>>,
    rows: u64,
}

impl<S> McapSink<S> {
    /// Creates `path` (which must not exist) and tees `inner`'s steps into it.
    pub fn create(inner: S, path: &Path) -> io::Result<Self> {
        let context = Context::new();
        let writer = McapWriter::new()
            .context(&context)
            .create_new_buffered_file(path)
            .map_err(|e| io::Error::other(format!("creating {}: {e}", path.display())))?;
        Ok(McapSink {
            inner,
            writer: Some(writer),
            context,
            scene: None,
            tf: None,
            plots: Vec::new(),
            followers: Vec::new(),
            leaders: Vec::new(),
            trails: Vec::new(),
            rows: 0,
        })
    }

    fn close(&mut self) -> io::Result<()> {
        if let Some(w) = self.writer.take() {
            w.close()
                .map_err(|e| io::Error::other(format!("closing run.mcap: {e}")))?;
        }
        Ok(())
    }
}

impl<S: Sink> Sink for McapSink<S> {
    fn begin(&mut self, followers: &[String], leaders: &[String]) -> io::Result<()> {
        self.inner.begin(followers, leaders)?;
        self.followers = followers.to_vec();
        self.leaders = leaders.to_vec();
        self.trails = vec![VecDeque::new(); followers.len()];
        let ctx = &self.context;
        self.scene = Some(ctx.channel_builder("/scene").build::<SceneUpdate>());
        self.tf = Some(ctx.channel_builder("/tf").build::<FrameTransforms>());
        self.plots = follower_channels(ctx, followers)?;
        Ok(())
    }

    fn record(&mut self, step: &Recorded) -> io::Result<()> {
        self.inner.record(step)?;
        let numbers: Vec<Numbers> = (0..step.followers.len())
            .map(|k| Numbers::of(step, k))
            .collect();
        self.write(step, &numbers);
        Ok(())
    }

    fn finish(&mut self) -> io::Result<()> {
        self.inner.finish()?;
        self.close()
    }
}

impl<S> McapSink<S> {
    /// Writes one recorded step with the followers' plotted numbers.
    pub(crate) fn write(&mut self, step: &Recorded, numbers: &[Numbers]) {
        let at = log_time(step.t);
        let meta = foxglove::PartialMetadata::with_log_time(at);
        let mut transforms = vec![world_to_ned(Some(step.t))];
        let trail_due = self.rows % TRAIL_EVERY == 0;
        for (k, (f, name)) in step.followers.iter().zip(&self.followers).enumerate() {
            if step.is_absent(k) {
                continue;
            }
            let eta = &f.vehicle.eta_earth;
            transforms.push(FrameTransform {
                timestamp: Some(timestamp(step.t)),
                parent_frame_id: "ned".into(),
                child_frame_id: name.clone(),
                translation: Some(vec3(eta[0], eta[1], eta[2])),
                rotation: Some(attitude(eta[3], eta[4])),
            });
            if trail_due {
                let trail = &mut self.trails[k];
                if trail.len() == TRAIL_POINTS {
                    trail.pop_front();
                }
                trail.push_back(Point3 {
                    x: eta[0],
                    y: eta[1],
                    z: eta[2],
                });
            }
            if let Some(channel) = self.plots.get(k) {
                let n = numbers.get(k).copied().unwrap_or_default();
                channel.log_with_meta(n.json(step.t).to_string().as_bytes(), meta);
            }
        }
        self.rows += 1;
        if let Some(tf) = &self.tf {
            tf.log_with_meta(&FrameTransforms { transforms }, meta);
        }
        if let Some(scene) = &self.scene {
            scene.log_with_meta(&scene_of(step, &self.followers, &self.leaders), meta);
            if trail_due {
                let trails = trails_of(step.t, &self.followers, &self.trails);
                if !trails.entities.is_empty() {
                    scene.log_with_meta(&trails, meta);
                }
            }
        }
    }
}

impl<S> Drop for McapSink<S> {
    fn drop(&mut self) {
        let _ = self.close();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use prost::Message;
    use shoal_core::leader::LeaderState;
    use shoal_sim::recorder::NullSink;
    use shoal_sim::FollowerSample;

    /// A follower whose data is missing at a step is in none of that step's messages.
    #[test]
    fn a_missing_follower_is_left_out_of_its_step_s_messages() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("run.mcap");
        let mut sink = McapSink::create(NullSink, &path).unwrap();
        let names = ["F1".to_string(), "F2".to_string()];
        let leaders = ["L1".to_string(), "L2".to_string(), "L3".to_string()];
        sink.begin(&names, &leaders).unwrap();
        let samples = [FollowerSample::default(), FollowerSample::default()];
        let states = [LeaderState::default(); 3];
        for (t, absent) in [(0.0, [false, false]), (0.1, [false, true])] {
            sink.record(&Recorded {
                t,
                followers: &samples,
                leaders: &states,
                hull_distance: &[0.0, 0.0],
                link_ages: &[],
                absent: &absent,
            })
            .unwrap();
        }
        sink.finish().unwrap();
        drop(sink);
        let bytes = std::fs::read(&path).unwrap();
        let mut f2_at = Vec::new();
        let mut tf = Vec::new();
        let mut scene_ids = Vec::new();
        for m in mcap::MessageStream::new(&bytes).unwrap() {
            let m = m.unwrap();
            match m.channel.topic.as_str() {
                "/followers/F2" => f2_at.push(m.log_time),
                "/tf" => {
                    let f = FrameTransforms::decode(&m.data[..]).unwrap();
                    tf.push(
                        f.transforms
                            .into_iter()
                            .map(|t| t.child_frame_id)
                            .collect::<Vec<_>>(),
                    );
                }
                "/scene" => {
                    let s = SceneUpdate::decode(&m.data[..]).unwrap();
                    if !s.entities.iter().any(|e| e.id.ends_with("trail")) {
                        scene_ids.push(s.entities.into_iter().map(|e| e.id).collect::<Vec<_>>());
                    }
                }
                _ => {}
            }
        }
        assert_eq!(f2_at, [0], "F2's series only at t = 0");
        assert_eq!(tf, [vec!["ned", "F1", "F2"], vec!["ned", "F1"]]);
        assert_eq!(
            scene_ids,
            [vec!["F1", "F2", "leaders"], vec!["F1", "leaders"]]
        );
    }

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
}
