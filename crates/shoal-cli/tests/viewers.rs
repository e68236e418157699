//! `shoal run --mcap`: run.mcap read back with the `mcap` crate — its channels and schemas,
//! message counts and time range, and decoded messages equal to timeseries.csv's rows.

#![cfg(feature = "mcap")]

use foxglove::messages::{FrameTransforms, SceneUpdate};
use prost::Message;
use std::collections::BTreeMap;
use std::process::Command;

/// timeseries.csv as (header, rows of numbers; NaN for an empty cell).
fn read_csv(path: &std::path::Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| {
            l.split(',')
                .map(|x| {
                    if x.is_empty() {
                        f64::NAN
                    } else {
                        x.parse().unwrap()
                    }
                })
                .collect()
        })
        .collect();
    (header, rows)
}

/// Runs shoal in `dir`; it must succeed.
fn shoal(dir: &std::path::Path, args: &[&str]) {
    let o = Command::new(env!("CARGO_BIN_EXE_shoal"))
        .args(args)
        .current_dir(dir)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

#[test]
fn run_mcap_holds_the_scene_the_frames_and_every_follower_s_series_at_simulated_time() {
    let dir = tempfile::tempdir().unwrap();
    shoal(
        dir.path(),
        &[
            "run",
            "-q",
            "--no-figures",
            "--mcap",
            "--horizon",
            "30",
            "--out",
            "res",
        ],
    );
    let bytes = std::fs::read(dir.path().join("res/run.mcap")).unwrap();
    let (header, rows) = read_csv(&dir.path().join("res/timeseries.csv"));
    assert_eq!(rows.len(), 301, "0 to 30 s at 10 Hz");
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();

    // channels, schemas, counts, time range
    let mut counts: BTreeMap<String, (String, String, u64)> = BTreeMap::new();
    let mut times = Vec::new();
    let mut f1 = Vec::new();
    let mut tf_f1 = Vec::new();
    let mut scenes = Vec::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let schema = m
            .channel
            .schema
            .as_ref()
            .map_or(String::new(), |s| s.name.clone());
        let e = counts.entry(m.channel.topic.clone()).or_insert((
            schema,
            m.channel.message_encoding.clone(),
            0,
        ));
        e.2 += 1;
        times.push(m.log_time);
        match m.channel.topic.as_str() {
            "/followers/F1" => {
                let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
                f1.push((m.log_time, v));
            }
            "/tf" => {
                let tf = FrameTransforms::decode(&m.data[..]).unwrap();
                let t = tf
                    .transforms
                    .iter()
                    .find(|t| t.child_frame_id == "F1")
                    .unwrap();
                let p = t.translation.unwrap();
                tf_f1.push((m.log_time, [p.x, p.y, p.z], tf.transforms.len()));
            }
            "/scene" => scenes.push(SceneUpdate::decode(&m.data[..]).unwrap()),
            _ => {}
        }
    }
    let expect = |topic: &str, schema: &str, encoding: &str, n: u64| {
        let got = counts
            .get(topic)
            .unwrap_or_else(|| panic!("no {topic}: {counts:?}"));
        assert_eq!(
            got,
            &(schema.to_string(), encoding.to_string(), n),
            "{topic}"
        );
    };
    // one scene per recorded step, and the trails once a second from t = 1 s (a trail needs
    // two points)
    expect("/scene", "foxglove.SceneUpdate", "protobuf", 301 + 30);
    expect("/tf", "foxglove.FrameTransforms", "protobuf", 301);
    for f in ["F1", "F2", "F3", "F4", "F5"] {
        expect(&format!("/followers/{f}"), "shoal.Follower", "json", 301);
    }
    assert_eq!(counts.len(), 7, "{counts:?}");
    assert_eq!(times.iter().min(), Some(&0));
    assert_eq!(
        times.iter().max(),
        Some(&30_000_000_000),
        "simulated time, ns"
    );

    // the decoded messages are timeseries.csv's rows
    for (row, (at, v)) in rows.iter().zip(&f1) {
        let t = row[0];
        assert_eq!(*at, (t * 1e9).round() as u64);
        assert_eq!(v["t"].as_f64().unwrap(), t);
        assert_eq!(
            v["ec_norm"].as_f64().unwrap(),
            row[col("F1.ec_norm")],
            "t = {t}"
        );
        assert_eq!(
            v["hull_distance"].as_f64().unwrap(),
            row[col("F1.hull_distance")]
        );
        assert_eq!(v["tau"]["u"].as_f64().unwrap(), row[col("F1.tau_u")]);
    }
    for (row, (at, p, n)) in rows.iter().zip(&tf_f1) {
        assert_eq!(*at, (row[0] * 1e9).round() as u64);
        assert_eq!(*p, [row[col("F1.x")], row[col("F1.y")], row[col("F1.z")]]);
        assert_eq!(*n, 6, "world → ned and ned → each follower");
    }
    // a scene: five followers, the leaders with their hull (four leaders: four faces)
    let first = &scenes[0];
    let ids: Vec<&str> = first.entities.iter().map(|e| e.id.as_str()).collect();
    assert_eq!(ids, ["F1", "F2", "F3", "F4", "F5", "leaders"]);
    let leaders = first.entities.last().unwrap();
    assert_eq!(leaders.spheres.len(), 4);
    assert_eq!(leaders.triangles[0].points.len(), 4 * 3);
    let arrow = first.entities[0].arrows[0].pose.unwrap().position.unwrap();
    assert_eq!(
        [arrow.x, arrow.y, arrow.z],
        [
            rows[0][col("F1.x")],
            rows[0][col("F1.y")],
            rows[0][col("F1.z")]
        ]
    );
    // the trails: each follower's, growing once a second
    let trails: Vec<&SceneUpdate> = scenes
        .iter()
        .filter(|s| s.entities.iter().any(|e| e.id.ends_with(" trail")))
        .collect();
    assert_eq!(
        trails.len(),
        30,
        "from the second update on (a trail needs two points)"
    );
    let last = trails.last().unwrap();
    assert_eq!(last.entities.len(), 5);
    assert_eq!(last.entities[0].lines[0].points.len(), 31);
}

/// Every message of an MCAP file as (topic, log time, bytes), in order.
fn messages(path: &std::path::Path) -> Vec<(String, u64, Vec<u8>)> {
    let bytes = std::fs::read(path).unwrap();
    mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| {
            let m = m.unwrap();
            (m.channel.topic.clone(), m.log_time, m.data.to_vec())
        })
        .collect()
}

#[test]
fn a_saved_run_exported_is_the_run_s_own_mcap_message_for_message() {
    let dir = tempfile::tempdir().unwrap();
    shoal(
        dir.path(),
        &[
            "run",
            "-q",
            "--no-figures",
            "--mcap",
            "--horizon",
            "12",
            "--out",
            "res",
        ],
    );
    shoal(dir.path(), &["export", "res", "--mcap", "again.mcap"]);
    let (own, again) = (
        messages(&dir.path().join("res/run.mcap")),
        messages(&dir.path().join("again.mcap")),
    );
    assert_eq!(
        own.len(),
        121 * 7 + 12,
        "121 rows: scene, tf, 5 series; 12 trail updates"
    );
    assert_eq!(own.len(), again.len());
    for (a, b) in own.iter().zip(&again) {
        assert_eq!((&a.0, a.1), (&b.0, b.1));
        assert!(a.2 == b.2, "{} at {} ns differs", a.0, a.1);
    }
    // not a run directory: bad input, nothing written
    let o = Command::new(env!("CARGO_BIN_EXE_shoal"))
        .args(["export", ".", "--mcap", "x.mcap"])
        .current_dir(dir.path())
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("is not a shoal run directory"));
    assert!(!dir.path().join("x.mcap").exists());
}

#[test]
fn without_mcap_no_run_mcap_is_written() {
    let dir = tempfile::tempdir().unwrap();
    shoal(
        dir.path(),
        &[
            "run",
            "-q",
            "--no-figures",
            "--horizon",
            "1",
            "--out",
            "res",
        ],
    );
    assert!(!dir.path().join("res/run.mcap").exists());
}
