#!/usr/bin/env bash
# Runs the Python consumer against a real alignd, as CI does, through what a real stream does:
#
# 1. alignd (unique prefix) and two consumers, a fast one (--csv) and a slow one (--slow-ms, so
#    that it falls behind); `sensor-replay --speed max` replays N1 samples (a 60 s sway file, 12 000
#    samples: more than the 4 096-sample attitude buffer);
# 2. alignd is stopped (SIGTERM, exit 0) and a new one started on the same prefix; a second replay
#    of N2 samples: the consumers see a new stream (seq back to 0) and carry on.
#
# Checks: both consumers exit 0 having accounted for N1 + N2 answers (received + reported lost)
# over 2 streams, and exactly their losses show in `seq` (per stream, the received seq plus the
# reported gaps are 0..N-1, ending with N-1); the slow one lost some; the fast one's rows of the
# first stream equal `sins-align align` on the same file, float for float (at --speed max alignd
# answers ~10^5 samples/s, faster than any Python consumer on a loaded machine: the fast one may
# lose some too, and sees them the same way); neither consumer nor sensor-replay prints
# iceoryx2's "No config file was loaded" warning.
# Everything it started is stopped and its files removed.
#
# Needs: `cargo build --release --workspace` and `pip install iceoryx2==0.10.0`.
# Environment: BIN (default target/release), PYTHON (default python3), SLOW_MS (default 2).
set -euo pipefail

ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
BIN=${BIN:-$ROOT/target/release}
PYTHON=${PYTHON:-python3}
SLOW_MS=${SLOW_MS:-2}
N1=12000 # 60 s at 200 Hz
N2=2000  # 10 s
TOTAL=$((N1 + N2))

fail() {
    echo "run_against_alignd.sh: FAILED: $*" >&2
    for log in alignd1.log alignd2.log fast.err slow.err replay1.err replay2.err; do
        if [[ -s "$WORK/$log" ]]; then
            echo "--- $log" >&2
            tail -n 30 "$WORK/$log" >&2
        fi
    done
    exit 1
}

for tool in alignd sensor-replay sins-align; do
    [[ -x "$BIN/$tool" ]] || { echo "missing $BIN/$tool: run cargo build --release --workspace" >&2; exit 1; }
done
"$PYTHON" -c 'import iceoryx2' 2>/dev/null || {
    echo "the iceoryx2 Python bindings are missing: $PYTHON -m pip install iceoryx2==0.10.0" >&2
    exit 1
}

PREFIX="py-$$-$(date +%s%N)"
WORK=$(mktemp -d "${TMPDIR:-/tmp}/sins-align-python.XXXXXX")
ALIGND=""
FAST=""
SLOW=""
cleanup() {
    for pid in $FAST $SLOW $ALIGND; do
        kill "$pid" 2>/dev/null || true
        wait "$pid" 2>/dev/null || true
    done
    rm -rf "$WORK"
}
trap cleanup EXIT

"$BIN/sins-align" simulate --scenario sway --duration 60 --out "$WORK/first" >/dev/null
"$BIN/sins-align" simulate --scenario sway --duration 10 --seed 2 --out "$WORK/second" >/dev/null
"$BIN/sins-align" align --input "$WORK/first/imu.csv" --output "$WORK/offline.csv" >/dev/null

"$BIN/alignd" run --latitude 34 --service-prefix "$PREFIX" >"$WORK/alignd1.log" 2>&1 &
ALIGND=$!

"$PYTHON" "$ROOT/examples/python/consumer.py" --prefix "$PREFIX" --count "$TOTAL" --timeout-s 60 \
    --csv >"$WORK/fast.csv" 2>"$WORK/fast.err" &
FAST=$!
"$PYTHON" "$ROOT/examples/python/consumer.py" --prefix "$PREFIX" --count "$TOTAL" --timeout-s 60 \
    --slow-ms "$SLOW_MS" >"$WORK/slow.out" 2>"$WORK/slow.err" &
SLOW=$!

# Each consumer says "ready" once subscribed: only then may the replay start.
for who in fast slow; do
    for _ in $(seq 1 300); do
        grep -qx ready "$WORK/$who.err" && break
        sleep 0.1
    done
    grep -qx ready "$WORK/$who.err" || fail "the $who consumer was not ready within 30 s"
done

replay() { # replay N INPUT
    "$BIN/sensor-replay" --service-prefix "$PREFIX" play --input "$2" --speed max \
        >"$WORK/replay$1.out" 2>"$WORK/replay$1.err" || fail "sensor-replay play $2 failed"
    cat "$WORK/replay$1.out"
}

wait_for() { # wait_for FILE REGEX: up to 60 s for a line of FILE to match
    for _ in $(seq 1 600); do
        grep -q "$2" "$1" && return
        sleep 0.1
    done
    fail "$(basename "$1") has no line matching $2 within 60 s"
}

stop_alignd() {
    kill -TERM "$ALIGND"
    local status=0
    wait "$ALIGND" || status=$?
    ALIGND=""
    [[ $status -eq 0 ]] || fail "alignd exited with $status after SIGTERM"
}

replay 1 "$WORK/first/imu.csv"
# The newest answers survive an overflow: both consumers get the last one of the first stream.
# Wait for it, so that no answer of the first stream is still buffered when the second begins
# (those a new stream overwrote could not be seen in seq).
last=$((N1 - 1))
wait_for "$WORK/fast.csv" ",$last,$last,[^,]*,[^,]*,[^,]*\$"
wait_for "$WORK/slow.out" "^seq=$last "
stop_alignd
"$BIN/alignd" run --latitude 34 --service-prefix "$PREFIX" >"$WORK/alignd2.log" 2>&1 &
ALIGND=$!
# The replay waits for alignd's subscriber on P/imu.
replay 2 "$WORK/second/imu.csv"

for who in FAST SLOW; do
    status=0
    wait "${!who}" || status=$?
    printf -v "$who" ''
    [[ $status -eq 0 ]] || fail "the ${who,,} consumer exited with $status"
done
stop_alignd

for err in fast.err slow.err replay1.err replay2.err; do
    if grep -q "No config file was loaded" "$WORK/$err"; then
        fail "$err has iceoryx2's \"No config file was loaded\" warning"
    fi
done

"$PYTHON" - "$WORK" "$N1" "$N2" <<'EOF' || fail "the consumers' accounting does not add up"
import csv, math, re, sys

work, n1, n2 = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])

def summary(err):
    text = open(f"{work}/{err}").read()
    m = re.findall(r"received (\d+) lost (\d+) streams (\d+)", text)
    assert m, f"{err}: no summary line"
    return tuple(map(int, m[-1])), text

def streams_of(seqs):
    """Splits the received seq into streams where seq goes back."""
    out, last = [], None
    for s in seqs:
        if last is None or s <= last:
            out.append([])
        out[-1].append(s)
        last = s
    return out

def check_accounting(who, seqs):
    """Every answer received or reported lost, and the losses exactly the gaps in seq."""
    (received, lost, streams), text = summary(f"{who}.err")
    assert streams == 2 and received + lost == n1 + n2, (who, received, lost, streams)
    assert len(seqs) == received, (who, len(seqs), received)
    reported = [int(n) for n in re.findall(r"gap: .*: (\d+) samples lost", text)]
    assert sum(reported) == lost, (who, sum(reported), lost)
    for a, b, n in re.findall(r"gap: seq (\d+) -> (\d+): (\d+) samples lost", text):
        assert int(b) - int(a) - 1 == int(n), (who, a, b, n)
    parts = streams_of(seqs)
    assert len(parts) == 2, (who, len(parts))
    for part, n in zip(parts, (n1, n2)):
        # Each stream ends with its last answer (an overflow drops the oldest); what is missing
        # before its first received answer and between answers is what was reported lost.
        assert part[-1] == n - 1, (who, "last seq", part[-1], n - 1)
        between = sum(b - a - 1 for a, b in zip(part, part[1:]))
        assert part[0] + between + len(part) == n, (who, part[0], between, len(part), n)
    return received, lost, len(reported)

# The fast consumer: its rows of the first stream equal the offline tool's, row for row.
rows = list(csv.DictReader(open(f"{work}/fast.csv")))
fast = check_accounting("fast", [int(r["seq"]) for r in rows])
first = rows[: next(i for i, r in enumerate(rows[1:], 1) if int(r["seq"]) <= int(rows[i - 1]["seq"]))]
offline = {float(r["t"]): r for r in csv.DictReader(open(f"{work}/offline.csv"))}
columns = [c for c in next(iter(offline.values())) if c != "status"]
compared = 0
for s in first:
    assert int(s["imu_seq"]) == int(s["seq"]), ("imu_seq", s["imu_seq"], s["seq"])
    if s["status"] == "initialising":
        continue
    o = offline[float(s["t"])]
    for c in columns:
        a, b = float(s[c]), float(o[c])
        assert a == b or (math.isnan(a) and math.isnan(b)), (c, s["t"], a, b)
    assert s["status"] == o["status"], (s["t"], s["status"], o["status"])
    compared += 1
assert compared > 0, compared

# The slow consumer: it fell behind, and saw every loss in seq.
seqs = [int(re.match(r"seq=(\d+) ", l).group(1)) for l in open(f"{work}/slow.out") if l.startswith("seq=")]
slow = check_accounting("slow", seqs)
assert slow[1] > 0, "the slow consumer lost nothing: it was not slower than the stream"
print(f"fast: {fast[0]} received, {fast[1]} lost ({fast[2]} gaps), {compared} rows equal to the "
      f"offline tool; slow: {slow[0]} received, {slow[1]} lost in {slow[2]} gaps; every loss in seq")
EOF

echo "run_against_alignd.sh: two consumers through a $N1-sample replay at --speed max, an alignd restart and a $N2-sample replay: passed"
