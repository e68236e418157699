//! The CPU features this binary was compiled to assume (`.cargo/config.toml` builds x86-64 for
//! x86-64-v3), checked first thing in `main`: on an older CPU, a clear message and exit code 2
//! instead of an illegal instruction somewhere in the first step. (Best effort: the check is
//! compiled for v3 as well, but it is a few feature tests of std's, which is built for the
//! baseline, and a push onto a Vec.)

/// The x86-64-v3 features the compiler may have used, which this CPU lacks (empty when all are
/// present, or when the binary was built without them).
pub fn missing_features() -> Vec<&'static str> {
    #[allow(unused_mut)]
    let mut missing = Vec::new();
    #[cfg(target_arch = "x86_64")]
    {
        macro_rules! check {
            ($($feature:tt),*) => {$(
                if cfg!(target_feature = $feature) && !std::is_x86_feature_detected!($feature) {
                    missing.push($feature);
                }
            )*};
        }
        check!("avx", "avx2", "fma", "bmi1", "bmi2", "lzcnt", "movbe", "f16c");
    }
    missing
}

/// The message for a CPU that lacks `missing`.
pub fn unsupported_message(missing: &[&str]) -> String {
    format!(
        "this shoal binary was built for x86-64-v3 CPUs (the project's .cargo/config.toml) and \
         this CPU lacks {}; build a portable binary with `RUSTFLAGS= cargo build --release`",
        missing.join(", ")
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_build_machine_has_every_feature_the_build_assumed() {
        // the tests run on the machine they were built for: nothing may be missing here
        assert!(missing_features().is_empty(), "{:?}", missing_features());
    }

    #[test]
    fn the_message_names_the_features_and_the_portable_build() {
        let m = unsupported_message(&["avx2", "fma"]);
        assert!(m.contains("avx2, fma"), "{m}");
        assert!(m.contains("RUSTFLAGS= cargo build --release"), "{m}");
    }
}
