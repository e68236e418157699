//! A receiving link fed any sequence of messages — valid envelopes from the right or a wrong
//! sender, of the right or another kind, any incarnation, sequence number, time and send stamp,
//! and raw junk — never panics (no overflow of its counters either), accounts for every message
//! exactly once (accepted or one drop counter), and reports finite latencies.
#![no_main]

use arbitrary::Arbitrary;
use libfuzzer_sys::fuzz_target;
use shoal_net::keys::Topic;
use shoal_net::link::{Ages, Link, Received};
use shoal_net::wire::{CommandMsg, Envelope, EstimateMsg, Payload, SCHEMA_VERSION};

#[derive(Debug, Arbitrary)]
enum Input {
    Message {
        right_sender: bool,
        estimate: bool,
        incarnation: u8,
        seq: u64,
        t: f64,
        sent_unix: f64,
        now: f64,
        arrival_unix: Option<f64>,
    },
    Junk(Vec<u8>, f64),
}

#[derive(Debug, Arbitrary)]
struct Case {
    late_after: Option<f64>,
    max_age: Option<f64>,
    inputs: Vec<Input>,
}

fuzz_target!(|case: Case| {
    let ages = Ages {
        late_after: case.late_after,
        max_age: case.max_age,
    };
    let mut link = Link::new("F2", Topic::Estimate);
    let mut accepted = 0u64;
    for input in &case.inputs {
        let received = match input {
            Input::Message {
                right_sender,
                estimate,
                incarnation,
                seq,
                t,
                sent_unix,
                now,
                arrival_unix,
            } => {
                let payload = if *estimate {
                    Payload::Estimate(EstimateMsg {
                        step: *seq,
                        t: *t,
                        xhat1: [1.0; 5],
                        xhat2: [0.0; 5],
                        position: [0.0; 3],
                    })
                } else {
                    Payload::Command(CommandMsg {
                        step: *seq,
                        t: *t,
                        tau: [0.0; 5],
                    })
                };
                let env = Envelope {
                    version: SCHEMA_VERSION,
                    sender: if *right_sender { "F2" } else { "F3" }.into(),
                    incarnation: u64::from(*incarnation),
                    sent_unix: *sent_unix,
                    seq: *seq,
                    payload,
                };
                let bytes = env.encode().expect("a message encodes");
                link.receive_at(&bytes, *now, ages, *arrival_unix)
            }
            Input::Junk(bytes, now) => link.receive(bytes, *now, ages),
        };
        if let Received::Accepted(p) = received {
            assert!(matches!(p, Payload::Estimate(_)), "accepted another kind");
            accepted += 1;
        }
    }
    let s = &link.stats;
    assert_eq!(s.accepted, accepted);
    let dropped = s.malformed
        + s.wrong_version
        + s.oversized
        + s.wrong_sender
        + s.duplicate
        + s.out_of_order
        + s.stale;
    assert_eq!(
        accepted + dropped,
        case.inputs.len() as u64,
        "a message not accounted for exactly once: {s:?}"
    );
    assert!(s.late <= s.accepted);
    if let Some(l) = link.latency() {
        assert!(l.p50_us.is_finite() && l.p99_us.is_finite() && l.max_us.is_finite());
        assert!(l.p50_us <= l.p99_us && l.p99_us <= l.max_us);
    }
});
