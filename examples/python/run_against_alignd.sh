#!/usr/bin/env bash
# Runs the Python consumer against a real alignd, as CI does:
#   alignd (unique prefix) + examples/python/consumer.py + sensor-replay (sway, 20 s, --speed max),
# then checks that the consumer printed COUNT samples (imu_seq 0..COUNT-1, in order) and exited 0,
# and that alignd exits 0 on SIGTERM. Everything it started is stopped and its files removed.
#
# Needs: `cargo build --release --workspace` and `pip install iceoryx2==0.10.0`.
# Environment: BIN (default target/release), PYTHON (default python3), COUNT (default 4000 =
# every answer of the 20 s run; the attitude subscriber buffer holds 4096).
set -euo pipefail

ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
BIN=${BIN:-$ROOT/target/release}
PYTHON=${PYTHON:-python3}
COUNT=${COUNT:-4000}

fail() {
    echo "run_against_alignd.sh: FAILED: $*" >&2
    for log in alignd.log consumer.err replay.err; do
        if [[ -s "$WORK/$log" ]]; then
            echo "--- $log" >&2
            tail -n 30 "$WORK/$log" >&2
        fi
    done
    exit 1
}

for tool in alignd sensor-replay; do
    [[ -x "$BIN/$tool" ]] || { echo "missing $BIN/$tool: run cargo build --release --workspace" >&2; exit 1; }
done
"$PYTHON" -c 'import iceoryx2' 2>/dev/null || {
    echo "the iceoryx2 Python bindings are missing: $PYTHON -m pip install iceoryx2==0.10.0" >&2
    exit 1
}

PREFIX="py-$$-$(date +%s%N)"
WORK=$(mktemp -d "${TMPDIR:-/tmp}/sins-align-python.XXXXXX")
ALIGND=""
CONSUMER=""
cleanup() {
    for pid in $CONSUMER $ALIGND; do
        kill "$pid" 2>/dev/null || true
        wait "$pid" 2>/dev/null || true
    done
    rm -rf "$WORK"
}
trap cleanup EXIT

"$BIN/alignd" run --latitude 34 --service-prefix "$PREFIX" >"$WORK/alignd.log" 2>&1 &
ALIGND=$!

"$PYTHON" "$ROOT/examples/python/consumer.py" --prefix "$PREFIX" --count "$COUNT" --timeout-s 30 \
    >"$WORK/consumer.out" 2>"$WORK/consumer.err" &
CONSUMER=$!

# The consumer prints "ready" once subscribed: only then may the replay start.
for _ in $(seq 1 300); do
    grep -qx ready "$WORK/consumer.out" && break
    kill -0 "$CONSUMER" 2>/dev/null || fail "the consumer exited before it was ready"
    sleep 0.1
done
grep -qx ready "$WORK/consumer.out" || fail "the consumer was not ready within 30 s"

"$BIN/sensor-replay" --service-prefix "$PREFIX" play --scenario sway --duration 20 --speed max \
    >"$WORK/replay.out" 2>"$WORK/replay.err" || fail "sensor-replay play failed"
cat "$WORK/replay.out"

status=0
wait "$CONSUMER" || status=$?
CONSUMER=""
[[ $status -eq 0 ]] || fail "the consumer exited with $status"

printed=$(grep -c '^seq=' "$WORK/consumer.out" || true)
[[ $printed -eq $COUNT ]] || fail "the consumer printed $printed samples, expected $COUNT"
awk -v n="$COUNT" '/^seq=/ { split($2, f, "="); if (f[2] != k++) { print "imu_seq " f[2] " at line " k; bad = 1 } }
    END { exit bad || k != n }' "$WORK/consumer.out" || fail "imu_seq is not 0..$((COUNT - 1)) in order"

kill -TERM "$ALIGND"
status=0
wait "$ALIGND" || status=$?
ALIGND=""
[[ $status -eq 0 ]] || fail "alignd exited with $status after SIGTERM"

echo "run_against_alignd.sh: the Python consumer received $printed of $COUNT attitude samples in order; alignd exited 0"
