#!/usr/bin/env bash
# Installs cargo-mutants (mutation testing) from crates.io into ~/.cargo/bin, unless a cargo-mutants
# of the pinned version is already on PATH. Used by docs/testing.md's commands and by .ci/run.
#   scripts/install-mutants.sh
set -euo pipefail
version="${CARGO_MUTANTS_VERSION:-26.2.0}"
if command -v cargo-mutants >/dev/null 2>&1 &&
    cargo mutants --version 2>/dev/null | grep -qF "$version"; then
    exit 0
fi
echo "== installing cargo-mutants $version from crates.io" >&2
cargo install --locked --quiet cargo-mutants --version "$version"
