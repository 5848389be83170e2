#!/usr/bin/env bash
# Soak test of alignd (issue 5, item 5): replays SOAK_S seconds of simulated 200 Hz `sway` data
# (default 3600 s = 720 000 samples) at maximum speed through alignd, then checks
#   * exact accounting from the final AlignStatus (`align-client status`):
#     received = accepted + rejected_total, published = accepted, rejected 0, dropped 0,
#     received = the number of samples sent, and the replay got an answer for every sample;
#   * flat memory: alignd's VmRSS (/proc/PID/status) grows by less than SOAK_RSS_KIB (default
#     1024 KiB) between a sample after warm-up (SOAK_WARMUP_S seconds of data if set, else
#     SOAK_WARMUP_PCT, default 20 % of the samples) and the end.
# Prints the figures. Exit 0 on success, 1 on a failed check.
#
#   tests/soak.sh                  # the 1-hour data set (takes a few minutes at max speed)
#   SOAK_S=600 tests/soak.sh       # the short version CI runs
#   SOAK_S=86400 SOAK_METHOD=trad tests/soak.sh   # a day of data through one method (issue 12)
#
# Uses the release binaries in target/release (builds them if missing), its own service
# prefix and temporary directory; stops every process it started on exit.
set -euo pipefail

SOAK_S=${SOAK_S:-3600}
SOAK_RSS_KIB=${SOAK_RSS_KIB:-1024}
SOAK_WARMUP_PCT=${SOAK_WARMUP_PCT:-20}
SOAK_METHOD=${SOAK_METHOD:-pkf}
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
BIN=${SOAK_BIN:-$ROOT/target/release}
if [[ ! -x $BIN/alignd || ! -x $BIN/sensor-replay || ! -x $BIN/align-client ]]; then
    (cd "$ROOT" && cargo build --release --workspace)
fi

PREFIX="soak-$$-$(date +%s%N)"
TMP=$(mktemp -d)
ALIGND_PID=""
REPLAY_PID=""
cleanup() {
    [[ -n $REPLAY_PID ]] && kill "$REPLAY_PID" 2>/dev/null || true
    if [[ -n $ALIGND_PID ]] && kill -0 "$ALIGND_PID" 2>/dev/null; then
        kill -TERM "$ALIGND_PID" 2>/dev/null || true
        for _ in $(seq 100); do kill -0 "$ALIGND_PID" 2>/dev/null || break; sleep 0.1; done
        kill -KILL "$ALIGND_PID" 2>/dev/null || true
    fi
    rm -rf "$TMP"
}
trap cleanup EXIT

samples=$(awk -v s="$SOAK_S" 'BEGIN { printf "%d", s * 200 }')
if [[ -n ${SOAK_WARMUP_S:-} ]]; then
    warmup=$(awk -v s="$SOAK_WARMUP_S" 'BEGIN { printf "%d", s * 200 }')
else
    warmup=$(( samples * SOAK_WARMUP_PCT / 100 ))
fi
echo "soak: ${SOAK_S} s of 200 Hz sway data = ${samples} samples at max speed, method ${SOAK_METHOD}, prefix ${PREFIX}"

"$BIN/alignd" run --latitude 34 --method "$SOAK_METHOD" --service-prefix "$PREFIX" 2>"$TMP/alignd.log" &
ALIGND_PID=$!

status_line() {
    "$BIN/align-client" --service-prefix "$PREFIX" status --count 1 --timeout-s 10 2>>"$TMP/client.log"
}
field() { # field NAME LINE
    sed -n "s/.*\b$1=\([^ ]*\).*/\1/p" <<<"$2"
}
rss_kib() {
    awk '/^VmRSS:/ { print $2 }' "/proc/$ALIGND_PID/status"
}

play() { # play DURATION_S FROM OUT
    "$BIN/sensor-replay" --service-prefix "$PREFIX" play --scenario sway --duration "$1" \
        --from "$2" --speed max --wait-subscriber-s 30 >>"$3" 2>>"$TMP/replay.log"
}

# Warm-up: the first SOAK_WARMUP_PCT % of the stream, then the first RSS sample once alignd has
# taken all of it. The rest of the stream then continues it (--from: same seq and times, so no
# gap).
warm_s=$(awk -v n="$warmup" 'BEGIN { printf "%.3f", n / 200 }')
start=$(date +%s.%N)
play "$warm_s" 0 "$TMP/warmup.out" || { echo "soak: FAIL: warm-up replay"; tail -20 "$TMP/replay.log"; exit 1; }
for _ in $(seq 100); do
    line=$(status_line || true)
    [[ $(field received "$line") == "$warmup" ]] && break
    sleep 0.2
done
received_warm=$(field received "$line")
rss_warm=$(rss_kib)

# The rest, sampling the RSS every 0.2 s meanwhile.
play "$SOAK_S" "$warmup" "$TMP/replay.out" &
REPLAY_PID=$!
rss_max=$rss_warm
while kill -0 "$REPLAY_PID" 2>/dev/null; do
    rss=$(rss_kib)
    (( rss > rss_max )) && rss_max=$rss
    sleep 0.2
done
replay_rc=0
wait "$REPLAY_PID" || replay_rc=$?
REPLAY_PID=""
end=$(date +%s.%N)
if [[ $replay_rc -ne 0 ]]; then
    echo "soak: FAIL: sensor-replay exited $replay_rc"; tail -20 "$TMP/replay.log"; exit 1
fi
# The status after the last sample: one interval (1 s) later, latest by history.
sleep 1.5
line=$(status_line)
rss_end=$(rss_kib)
kill -0 "$ALIGND_PID" || { echo "soak: FAIL: alignd died"; tail -20 "$TMP/alignd.log"; exit 1; }

echo "soak: warm-up: $(cat "$TMP/warmup.out")"
echo "soak: rest:    $(cat "$TMP/replay.out")"
echo "soak: status: $line"
fail=0
check() { # check DESCRIPTION CONDITION...
    local what=$1; shift
    if "$@"; then echo "soak: ok   $what"; else echo "soak: FAIL $what"; fail=1; fi
}
received=$(field received "$line")
accepted=$(field accepted "$line")
rejected=$(field rejected_total "$line")
published=$(field published "$line")
dropped=$(field dropped "$line")
seconds=$(awk -v a="$start" -v b="$end" 'BEGIN { printf "%.1f", b - a }')
rate=$(awk -v n="$samples" -v a="$start" -v b="$end" 'BEGIN { printf "%.0f", n / (b - a) }')
check "received = accepted + rejected ($received = $accepted + $rejected)" \
    test "$received" -eq $(( accepted + rejected ))
check "published = accepted ($published = $accepted)" test "$published" -eq "$accepted"
check "received = samples sent ($received = $samples)" test "$received" -eq "$samples"
check "nothing rejected or dropped (rejected $rejected, dropped $dropped)" \
    test "$rejected" -eq 0 -a "$dropped" -eq 0
rest=$(( samples - warmup ))
check "every warm-up sample answered ($warmup)" \
    grep -q "answered $warmup of $warmup by alignd" "$TMP/warmup.out"
check "every later sample answered ($rest)" grep -q "answered $rest of $rest by alignd" "$TMP/replay.out"
if [[ -z $rss_warm ]]; then
    echo "soak: FAIL no warm-up RSS sample (the replay ended before ${warmup} samples were received)"
    fail=1
else
    growth=$(( rss_end - rss_warm ))
    check "alignd VmRSS ${rss_warm} KiB after ${received_warm} samples -> ${rss_end} KiB at the end (max ${rss_max} KiB): growth ${growth} KiB < ${SOAK_RSS_KIB} KiB" \
        test "$growth" -lt "$SOAK_RSS_KIB"
fi
echo "soak: ${samples} samples in ${seconds} s (${rate} samples/s end to end)"
if [[ $fail -ne 0 ]]; then
    echo "soak: FAILED"; tail -20 "$TMP/alignd.log"; exit 1
fi
echo "soak: passed"
