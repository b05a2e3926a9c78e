#!/usr/bin/env bash
# The full test command: set-up, formatting and lint checks, then every test in the
# optimised profile (numerical tests are only meaningful optimised).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
cargo fmt --all -- --check
cargo clippy --release --all-targets -- -D warnings
cargo test --release
