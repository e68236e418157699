//! The wire decoder must never panic, whatever the bytes arriving on a key: every input is a
//! message or a typed error. What it accepts is what the receivers rely on: the schema version
//! of this build, finite numbers only, and an encoding that round-trips exactly.
#![no_main]

use libfuzzer_sys::fuzz_target;
use shoal_net::wire::{Envelope, MAX_MESSAGE_BYTES, SCHEMA_VERSION};

fuzz_target!(|data: &[u8]| {
    let Ok(env) = Envelope::decode(data) else {
        return;
    };
    assert!(data.len() <= MAX_MESSAGE_BYTES);
    assert_eq!(env.version, SCHEMA_VERSION);
    assert!(
        env.sent_unix.is_finite(),
        "accepted a non-finite send stamp"
    );
    let t = env.payload.time();
    assert!(t.is_finite(), "accepted a non-finite time");
    // what was accepted encodes again and decodes to the same message, bit for bit (compared
    // as encodings: a telemetry's link ages may be NaN, "nothing received yet")
    let again = env.encode().expect("an accepted message encodes");
    let back = Envelope::decode(&again).expect("its own encoding decodes");
    assert_eq!(back.encode().expect("encodes"), again);
});
