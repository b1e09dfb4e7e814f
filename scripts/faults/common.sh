# Shared by the fault campaigns (kill, diskfull): the commands under test,
# each writing into the directory it is given, and what of their output is
# compared with an uninterrupted run's. Sourced, not run.
export XDG_RUNTIME_DIR=${XDG_RUNTIME_DIR:-/tmp} LP_NUM_THREADS=${LP_NUM_THREADS:-1}
SIM=target/release/sim
AGENT="target/release/agent --device cpu --threads 2"
BENCH=target/release/bench

# The command of each campaign, writing into $1.
cmd_collect() { echo "$SIM collect --hours 0.3 --vehicles 5..10 --pedestrians 5..10 --episode-seconds 20..40 --workers 2 --out $1"; }
cmd_train() { echo "$AGENT train squeeze --profile cpu --batch 8 --max-steps 300 --checkpoint-every 20 --val-every 1000000 --data ${DATA:-$WORK/data} --out $1"; }
cmd_bench_expert() { echo "$BENCH nocrash --driver expert --routes 0..3 --traffic Empty,Regular --reps 1 --videos none --results $1"; }
cmd_bench_squeeze() { echo "$BENCH nocrash --driver squeeze --conditions Training --traffic Empty --routes 0..2 --reps 1 --videos none --results $1"; }

# What is compared: one line per file, its name and checksum.
digest_collect() { (cd "$1" && sha256sum collection.ron episode_*.sam | sort -k2); }
digest_train() {
  (cd "$1" && sha256sum last.ckpt && sed -E 's/"steps_per_s":[^,}]*//' metrics.jsonl | sha256sum)
}
digest_bench() { find "$1" -name 'episodes*.jsonl' -exec cat {} + | sort | sha256sum; }
digest_bench_expert() { digest_bench "$@"; }
digest_bench_squeeze() { digest_bench "$@"; }
# Bytes of the files whose checksums differ (0 when all match).
lost_bytes() {
  local ref=$1 got=$2
  diff <(echo "$ref") <(echo "$got") | awk '/^</ {print $NF}' | sort -u | while read -r f; do
    [ -n "$f" ] && [ -f "$REF/$f" ] && stat -c %s "$REF/$f"
  done | awk '{s += $1} END {print s + 0}'
}


# The training campaigns' data: a small collection of its own, once.
train_data() {
  [ -f "$WORK/data/collection.ron" ] && [ -n "$(ls "$WORK"/data/*.sam 2>/dev/null)" ] ||
    $SIM collect --hours 0.1 --vehicles 5..10 --pedestrians 5..10 --episode-seconds 20..40 --out "$WORK/data" >>"$LOG" 2>&1
}
