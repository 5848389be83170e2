#!/usr/bin/env bash
# The demo: a simulated swaying ship through the real daemon, as separate processes over iceoryx2 IPC.
#
#   sins-align simulate (sway, 600 s, 200 Hz) → sensor-replay play --speed 100 → alignd → align-client watch
#
# then the same file aligned offline, and a table of the final attitude error against the simulated
# truth per angle for the streamed and the offline attitude. Uses its own service prefix; stops
# everything it started and removes its files. Options: SCENARIO (default sway), SEED (default 1).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")"
SCENARIO=${SCENARIO:-sway}
SEED=${SEED:-1}

echo "== building (release)"
cargo build --release --workspace --quiet
BIN=target/release
# iceoryx2 warns once per process that it runs on its built-in defaults (no config file): harmless.
export RUST_LOG=${RUST_LOG:-info,iceoryx2_bb_loggers=error}
PREFIX="demo-$$-$(date +%s%N)"
WORK=$(mktemp -d "${TMPDIR:-/tmp}/sins-align-demo.XXXXXX")
ALIGND=""
WATCH=""
cleanup() {
    for pid in $WATCH $ALIGND; do
        kill "$pid" 2>/dev/null || true
        wait "$pid" 2>/dev/null || true
    done
    rm -rf "$WORK"
}
trap cleanup EXIT

echo "== simulating scenario '$SCENARIO' (seed $SEED)"
"$BIN/sins-align" simulate --scenario "$SCENARIO" --seed "$SEED" --out "$WORK"
SAMPLES=$(grep -vc '^#' "$WORK/imu.csv")
SAMPLES=$((SAMPLES - 1))

echo "== starting alignd (prefix $PREFIX) and a subscriber"
"$BIN/alignd" run --service-prefix "$PREFIX" --latitude 34 >"$WORK/alignd.log" 2>&1 &
ALIGND=$!
"$BIN/align-client" --service-prefix "$PREFIX" watch --csv --count "$SAMPLES" --timeout-s 60 \
    >"$WORK/streamed.csv" 2>"$WORK/watch.log" &
WATCH=$!
# The header is printed once the subscriber exists: from then on no answer can be missed.
for _ in $(seq 1 200); do
    [[ -s "$WORK/streamed.csv" ]] && break
    kill -0 "$WATCH" 2>/dev/null || { cat "$WORK/watch.log" >&2; exit 1; }
    sleep 0.05
done

# 100× real time (20 000 samples/s, 6 s): the subscriber writing CSV keeps up even on a busy machine
# (at --speed max a consumer slower than alignd loses its oldest samples, by design).
echo "== replaying $SAMPLES samples at 100x real time"
"$BIN/sensor-replay" --service-prefix "$PREFIX" play --input "$WORK/imu.csv" --speed 100
wait "$WATCH"
WATCH=""
"$BIN/align-client" --service-prefix "$PREFIX" status --count 1 --timeout-s 5 || true
kill -TERM "$ALIGND"
wait "$ALIGND"
ALIGND=""

echo "== aligning the same file offline"
"$BIN/sins-align" align --input "$WORK/imu.csv" --latitude 34 --output "$WORK/offline.csv" >/dev/null

echo
echo "Final attitude error against the simulated truth ($SCENARIO, seed $SEED, method pkf; arcsec):"
echo
(cd "$WORK" && "$OLDPWD/$BIN/sins-align" errors --truth truth.csv streamed.csv offline.csv)
