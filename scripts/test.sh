#!/usr/bin/env bash
# The full test command: set-up, formatting and lint checks, every Rust test in the
# optimised profile (numerical tests are only meaningful optimised), then the FMU packed
# and driven by fmpy, libcosimpy and fmu-manipulation-toolbox's checker (tests/fmpy).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
if [ ! -x .venv/bin/python ]; then
  python3 -m venv .venv
fi
.venv/bin/pip install -q --disable-pip-version-check -r tests/fmpy/requirements.txt
cargo fmt --all -- --check
cargo clippy --release --all-targets -- -D warnings
cargo test --release
cargo build --release
target/release/eulerbush fmu --out target/fmu
EULERBUSH_FMU="$PWD/target/fmu/EulerBush.fmu" .venv/bin/python -m pytest -q tests/fmpy
