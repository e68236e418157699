//! The live view, as a Foxglove client sees it: `shoal run --live` advertises its channels over
//! the Foxglove WebSocket protocol, sends scenes with every vehicle and leader in them and
//! plot samples per follower — and its outputs are those of the same run without `--live`.
//! (The client tests need `--features live`; the option checks run in every build.)

use std::process::Command;

fn shoal() -> Command {
    Command::new(env!("CARGO_BIN_EXE_shoal"))
}

#[cfg(feature = "live")]
mod client {
    use super::shoal;
    use foxglove::messages::SceneUpdate;
    use foxglove::Decode;
    use serde_json::Value;
    use std::collections::HashMap;
    use std::io::{BufRead, BufReader};
    use std::process::Stdio;
    use std::time::{Duration, Instant};
    use tungstenite::client::IntoClientRequest;
    use tungstenite::Message;

    type Socket = tungstenite::WebSocket<tungstenite::stream::MaybeTlsStream<std::net::TcpStream>>;

    /// A `shoal` serving live, connected to as a Foxglove client: the child, the socket and a
    /// thread that keeps reading the child's stderr (and returns it) so that it never blocks.
    struct Served {
        child: std::process::Child,
        ws: Socket,
        /// Taken once, by the read that fails or by `succeeded`.
        said: Option<std::thread::JoinHandle<String>>,
        /// The run's output directory, if the test wants its summary on a failure.
        out: Option<std::path::PathBuf>,
        /// Binary messages read, and the server's status messages.
        binary: usize,
        statuses: Vec<String>,
    }

    fn serve(cmd: &mut std::process::Command) -> Served {
        let mut child = cmd
            .args(["--live", "--live-addr", "127.0.0.1:0", "--live-wait"])
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        // the port it chose
        let mut stderr = BufReader::new(child.stderr.take().unwrap());
        let url = loop {
            let mut line = String::new();
            assert!(
                stderr.read_line(&mut line).unwrap() > 0,
                "shoal ended before serving"
            );
            if let Some(url) = line.trim().strip_prefix("shoal: live view on ") {
                break url.to_string();
            }
        };
        let said = std::thread::spawn(move || {
            let mut rest = String::new();
            for line in stderr.lines() {
                rest.push_str(&line.unwrap());
                rest.push('\n');
            }
            rest
        });
        let mut request = url.as_str().into_client_request().unwrap();
        request
            .headers_mut()
            .insert("Sec-WebSocket-Protocol", "foxglove.sdk.v1".parse().unwrap());
        let (ws, response) = tungstenite::connect(request).unwrap();
        assert_eq!(
            response.headers()["Sec-WebSocket-Protocol"],
            "foxglove.sdk.v1"
        );
        Served {
            child,
            ws,
            said: Some(said),
            out: None,
            binary: 0,
            statuses: Vec::new(),
        }
    }

    impl Served {
        /// The next message from the server. When the connection fails (the server went away
        /// before the test had what it waits for), panics with shoal's exit status and what it
        /// said, which tell why.
        fn read(&mut self) -> Message {
            match self.ws.read() {
                Ok(m) => {
                    match &m {
                        Message::Binary(_) => self.binary += 1,
                        Message::Text(text) if text.contains("\"status\"") => {
                            self.statuses.push(text.to_string())
                        }
                        _ => {}
                    }
                    m
                }
                Err(e) => {
                    let deadline = Instant::now() + Duration::from_secs(30);
                    let status = loop {
                        match self.child.try_wait() {
                            Ok(Some(status)) => break status.to_string(),
                            _ if Instant::now() > deadline => {
                                let _ = self.child.kill();
                                break "still running after 30 s (killed)".to_string();
                            }
                            _ => std::thread::sleep(Duration::from_millis(50)),
                        }
                    };
                    let said = self.said.take().and_then(|h| h.join().ok());
                    let said = said.unwrap_or_default();
                    // a run that ended normally says in its summary what its processes did
                    let summary = self
                        .out
                        .as_ref()
                        .and_then(|out| std::fs::read_to_string(out.join("summary.json")).ok())
                        .and_then(|text| serde_json::from_str::<Value>(&text).ok())
                        .map(|v| format!("events {}\nnetwork {}", v["events"], v["network"]))
                        .unwrap_or_default();
                    panic!(
                        "the live connection failed ({e}) after {} binary messages; the \
                         server's status messages: {:?}; shoal: {status}; it said:\n{said}\n{summary}",
                        self.binary, self.statuses
                    );
                }
            }
        }

        /// Waits for the child; panics with what it said unless it succeeded.
        fn succeeded(mut self) {
            drop(self.ws);
            let status = self.child.wait().unwrap();
            let said = self.said.take().unwrap().join().unwrap();
            assert!(status.success(), "shoal failed: {said}");
        }
    }

    #[test]
    fn a_foxglove_client_receives_the_channels_a_scene_and_plots() {
        let dir = tempfile::tempdir().unwrap();
        let live_out = dir.path().join("live");
        let plain_out = dir.path().join("plain");
        let mut served = serve(
            shoal()
                .args(["run", "--horizon", "20", "--no-figures", "-q", "--out"])
                .arg(&live_out)
                .args(["--live-speed", "10"]),
        );

        // every channel advertised: topic → (id, encoding, schema name)
        let wanted = [
            "/scene",
            "/tf",
            "/followers/F1",
            "/followers/F2",
            "/followers/F3",
            "/followers/F4",
            "/followers/F5",
        ];
        let deadline = Instant::now() + Duration::from_secs(30);
        let mut channels: HashMap<String, (u64, String, String)> = HashMap::new();
        let mut server_name = None;
        while !wanted.iter().all(|t| channels.contains_key(*t)) {
            assert!(Instant::now() < deadline, "advertised only {channels:?}");
            if let Message::Text(text) = served.read() {
                let v: Value = serde_json::from_str(&text).unwrap();
                match v["op"].as_str() {
                    Some("serverInfo") => server_name = v["name"].as_str().map(String::from),
                    Some("advertise") => {
                        for c in v["channels"].as_array().unwrap() {
                            channels.insert(
                                c["topic"].as_str().unwrap().into(),
                                (
                                    c["id"].as_u64().unwrap(),
                                    c["encoding"].as_str().unwrap().into(),
                                    c["schemaName"].as_str().unwrap().into(),
                                ),
                            );
                        }
                    }
                    _ => {}
                }
            }
        }
        assert_eq!(server_name.as_deref(), Some("shoal"));
        let scene = &channels["/scene"];
        assert_eq!(
            (scene.1.as_str(), scene.2.as_str()),
            ("protobuf", "foxglove.SceneUpdate")
        );
        assert_eq!(channels["/followers/F3"].1, "json");

        // subscribe: 1 = the scene, 2 = F3's plots (the run starts with this)
        let subscribe = serde_json::json!({
            "op": "subscribe",
            "subscriptions": [
                {"id": 1, "channelId": scene.0},
                {"id": 2, "channelId": channels["/followers/F3"].0},
            ],
        });
        served
            .ws
            .send(Message::Text(subscribe.to_string().into()))
            .unwrap();

        let mut scenes = Vec::new();
        let mut plots = Vec::new();
        while scenes.len() < 5 || plots.len() < 5 {
            assert!(
                Instant::now() < deadline,
                "{} scenes, {} plot samples",
                scenes.len(),
                plots.len()
            );
            let Message::Binary(bytes) = served.read() else {
                continue;
            };
            // opcode 1: message data, subscription id, log time, payload
            if bytes[0] != 1 {
                continue;
            }
            let subscription = u32::from_le_bytes(bytes[1..5].try_into().unwrap());
            let payload = &bytes[13..];
            match subscription {
                1 => scenes.push(SceneUpdate::decode(payload).unwrap()),
                2 => plots.push(serde_json::from_slice::<Value>(payload).unwrap()),
                other => panic!("data for subscription {other}"),
            }
        }
        for scene in &scenes {
            let ids: Vec<&str> = scene.entities.iter().map(|e| e.id.as_str()).collect();
            assert_eq!(ids, ["F1", "F2", "F3", "F4", "F5", "leaders"]);
            let leaders = &scene.entities[5];
            assert_eq!(leaders.spheres.len(), 4);
            // six segments between four leaders
            assert_eq!(leaders.lines[0].points.len(), 12);
            for e in &scene.entities[..5] {
                let p = e.arrows[0]
                    .pose
                    .as_ref()
                    .unwrap()
                    .position
                    .as_ref()
                    .unwrap();
                assert!(p.x.is_finite() && p.y.is_finite() && p.z.is_finite());
                assert_eq!(e.frame_id, "ned");
            }
        }
        // the vehicles move between scenes
        let x_of = |s: &SceneUpdate| {
            let p = s.entities[2].arrows[0].pose.as_ref().unwrap();
            p.position.as_ref().unwrap().x
        };
        assert_ne!(x_of(&scenes[0]), x_of(scenes.last().unwrap()));
        // plot samples: simulated time rises, the errors are numbers
        let times: Vec<f64> = plots.iter().map(|p| p["t"].as_f64().unwrap()).collect();
        assert!(times.windows(2).all(|w| w[1] > w[0]), "{times:?}");
        for p in &plots {
            assert!(p["ec_norm"].as_f64().unwrap() >= 0.0);
            assert!(p["tau"]["u"].as_f64().unwrap().is_finite());
        }

        served.succeeded();

        // the same run without the live view writes the same series
        let plain = shoal()
            .args(["run", "--horizon", "20", "--no-figures", "-q", "--out"])
            .arg(&plain_out)
            .output()
            .unwrap();
        assert!(plain.status.success());
        let read = |d: &std::path::Path| std::fs::read(d.join("timeseries.csv")).unwrap();
        assert!(
            read(&live_out) == read(&plain_out),
            "--live changed timeseries.csv"
        );
    }

    /// The real-time fleet through OS processes, served live: the collector's view of every
    /// vehicle reaches the client as scenes.
    ///
    /// The run is 10 s long, although 3 scenes take 0.3 s (the collector records at 10 Hz): on
    /// a loaded machine the processes can be ready seconds after the fleet's common start, and
    /// the collector then catches up on the steps it missed in a burst that the live view, paced
    /// by the wall clock, shows as one scene. Scenes must still come after that.
    #[test]
    fn a_foxglove_client_sees_the_real_time_fleet() {
        let dir = tempfile::tempdir().unwrap();
        let mut served = serve(
            shoal()
                .args([
                    "fleet",
                    "--clock",
                    "real-time",
                    "--dt",
                    "0.01",
                    "--horizon",
                    "10",
                ])
                .args(["--no-figures", "-q", "--out"])
                .arg(dir.path().join("fleet")),
        );
        served.out = Some(dir.path().join("fleet"));
        let deadline = Instant::now() + Duration::from_secs(60);
        let scene_id = loop {
            assert!(Instant::now() < deadline, "no /scene advertised");
            if let Message::Text(text) = served.read() {
                let v: Value = serde_json::from_str(&text).unwrap();
                if v["op"] == "advertise" {
                    if let Some(c) = v["channels"]
                        .as_array()
                        .unwrap()
                        .iter()
                        .find(|c| c["topic"] == "/scene")
                    {
                        break c["id"].as_u64().unwrap();
                    }
                }
            }
        };
        let subscribe = serde_json::json!({
            "op": "subscribe",
            "subscriptions": [{"id": 7, "channelId": scene_id}],
        });
        served
            .ws
            .send(Message::Text(subscribe.to_string().into()))
            .unwrap();
        let mut scenes = Vec::new();
        while scenes.len() < 3 {
            assert!(Instant::now() < deadline, "{} scenes", scenes.len());
            let Message::Binary(bytes) = served.read() else {
                continue;
            };
            if bytes[0] == 1 && u32::from_le_bytes(bytes[1..5].try_into().unwrap()) == 7 {
                scenes.push(SceneUpdate::decode(&bytes[13..]).unwrap());
            }
        }
        for scene in &scenes {
            let ids: Vec<&str> = scene.entities.iter().map(|e| e.id.as_str()).collect();
            assert_eq!(ids, ["F1", "F2", "F3", "F4", "F5", "leaders"]);
        }
        served.succeeded();
    }

    /// A port that is taken is a clear error, before anything is written.
    #[test]
    fn a_port_in_use_is_a_clear_error() {
        let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        let port = taken.local_addr().unwrap().port();
        let dir = tempfile::tempdir().unwrap();
        let out = shoal()
            .args([
                "run",
                "--horizon",
                "1",
                "--no-figures",
                "-q",
                "--live",
                "--out",
            ])
            .arg(dir.path().join("r"))
            .args(["--live-addr", &format!("127.0.0.1:{port}")])
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2));
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            err.contains(&format!("cannot listen on 127.0.0.1:{port}")),
            "{err}"
        );
        // nothing left behind, not even the staging directory
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
    }
}

/// Without the feature, `--live` says how to get it.
#[cfg(not(feature = "live"))]
#[test]
fn without_the_feature_live_says_how_to_build_it() {
    let out = shoal()
        .args(["run", "--horizon", "1", "--no-figures", "-q", "--live"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--features live"), "{err}");
}

#[test]
fn a_bad_live_address_is_refused_naming_the_option() {
    let out = shoal()
        .args(["run", "--horizon", "1", "--no-figures", "-q", "--live"])
        .args(["--live-addr", "localhost"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--live-addr"), "{err}");
}
