#!/usr/bin/env bash
# CI for the Python package: builds and installs it (`pip install ./python`, PyO3 + maturin, with
# pytest and iceoryx2==0.10.0 from PyPI), then runs its pytest suite, the stream tests against a
# live alignd and sensor-replay included (each test on its own service prefix; alignd is stopped
# with SIGTERM, so its iceoryx2 resources are released).
#
# Needs: `cargo build --release --workspace` (the tests run sins-align, alignd and sensor-replay).
# Environment: SINS_ALIGN_BIN (default target/release), PYTHON (default python3),
# CARGO_TARGET_DIR (default target/python, so the extension's build stays under target/).
set -euo pipefail

HERE=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
ROOT=$(cd "$HERE/.." && pwd)
PYTHON=${PYTHON:-python3}
export SINS_ALIGN_BIN=${SINS_ALIGN_BIN:-$ROOT/target/release}
export CARGO_TARGET_DIR=${CARGO_TARGET_DIR:-$ROOT/target/python}
# A missing binary fails the tests instead of skipping them.
export SINS_ALIGN_REQUIRE_BINARIES=1

for tool in sins-align alignd sensor-replay; do
    [[ -x "$SINS_ALIGN_BIN/$tool" ]] || {
        echo "python/ci.sh: missing $SINS_ALIGN_BIN/$tool: run cargo build --release --workspace" >&2
        exit 1
    }
done

"$PYTHON" -m pip install --quiet --disable-pip-version-check "$HERE[test]"

# From a directory of its own, so that `import sins_align` is the installed package (with its
# native module), not the source directory, and pytest leaves no cache in the tree.
WORK=$(mktemp -d "${TMPDIR:-/tmp}/sins-align-pytest.XXXXXX")
trap 'rm -rf "$WORK"' EXIT
cd "$WORK"
"$PYTHON" -m pytest -p no:cacheprovider -q "$HERE/tests"
