#!/usr/bin/env bash
# The rt-reference README's scale-out recipes, run as a user would run them (issue 17):
#   shards_on_engines.sh parallel BIN_DIR SOURCE_DIR WORK_DIR
#       GNU parallel renders 4 shards; `rt-reference merge` must equal the one-shot render bit for bit.
#   shards_on_engines.sh slurm BIN_DIR SOURCE_DIR WORK_DIR
#       a one-node Slurm cluster (munged, slurmctld, slurmd on localhost, every file under WORK_DIR,
#       started and stopped here) runs the README's `sbatch --array` script with --checkpoint; one
#       task is requeued while it runs (Slurm kills it) and resumes from its checkpoint; the merge
#       must equal the one-shot render bit for bit.
# Exit 0: passed; 77: skipped (a package is missing; the reason on the last line); else failed.
set -euo pipefail
MODE="$1" BIN="$2" SRC="$3" W="$4"
RT="$BIN/rt-reference"
skip() { echo "SKIP: $*"; exit 77; }
fail() { echo "FAIL: $*"; exit 1; }

# A tiny scene (the small blob in its cube map, 16 x 16) so that the tests stay fast.
mkdir -p "$W/shards"
cat >"$W/scene.json" <<EOF
{"camera": {"position": [0.0, 0.07, 0.1], "target": [0.0, 0.0, 0.0], "up": [0, 1, 0], "fov_y_deg": 45, "resolution": [16, 16]},
 "mesh": {"obj": "$SRC/scenes/small/blob.obj"},
 "material": {"base_color": [0.55, 0.18, 0.14], "roughness": 0.2, "ior": 1.38},
 "lights": [{"type": "scope", "intensity": [0.006, 0.006, 0.006], "inner_deg": 20, "outer_deg": 35}],
 "environment": {"cube": "$SRC/scenes/small/cube"}}
EOF

# Bit for bit: the merged image (every channel) equals the one-shot render.
same_image() { cmp -s "$1" "$2" || fail "$2 differs from the one-shot render $1"; }

run_parallel() {
  command -v parallel >/dev/null || skip "GNU parallel is not installed (Debian package parallel)"
  local spp=64
  "$RT" render "$W/scene.json" --spp $spp --seed 1 --threads 2 --out "$W/oneshot.exr" 2>/dev/null
  # The README's recipe, with 4 shards.
  parallel -j2 "$RT" render "$W/scene.json" --spp $spp --seed 1 --threads 1 \
      --shard {}/4 --out "$W/shards/s{}.exr" ::: $(seq 0 3) 2>"$W/parallel.log" || { cat "$W/parallel.log"; fail "parallel failed"; }
  "$RT" merge "$W"/shards/s*.exr --out "$W/merged.exr" 2>/dev/null
  # The EXR files are written by one writer from equal pixels: equal bytes mean equal images.
  same_image "$W/oneshot.exr" "$W/merged.exr"
  echo "parallel: 4 shards merged, bit-identical to the one-shot render"
}

run_slurm() {
  local daemon
  for daemon in munged slurmctld slurmd sbatch scontrol squeue; do
    command -v "$daemon" >/dev/null || skip "$daemon is not installed (Debian packages slurm-wlm and munge)"
  done
  [ "$(id -u)" = 0 ] || skip "slurmd must run as root to start jobs"
  local host port spp=16384 shards=4 every=0.1
  host="$(hostname -s)"
  port=$((20000 + $$ % 20000))  # ports of this run alone: other runs may hold the defaults
  PIDS=()  # global: the EXIT trap runs after this function has returned
  # Sockets live under a short path of their own (a Unix socket path is at most 108 bytes; the
  # test's scratch folder can be longer): munge's socket and slurmd's spool.
  RUN="$(mktemp -d /tmp/envmap-slurm.XXXXXX)"
  cleanup() {
    # Jobs first (slurmd's steps would outlive it), then the daemons, newest first.
    if [ -n "${JOB:-}" ]; then
      scancel --quiet "$JOB" 2>/dev/null || true
      for _ in $(seq 50); do [ -z "$(squeue -h -j "$JOB" -o %i 2>/dev/null)" ] && break; sleep 0.1; done
    fi
    local i p
    for ((i = ${#PIDS[@]} - 1; i >= 0; --i)); do
      p=${PIDS[i]}
      kill "$p" 2>/dev/null || continue
      for _ in $(seq 50); do kill -0 "$p" 2>/dev/null || break; sleep 0.1; done
      kill -9 "$p" 2>/dev/null || true
      wait "$p" 2>/dev/null || true
    done
    rm -rf "$RUN"
  }
  trap cleanup EXIT
  trap 'exit 143' TERM INT  # a timeout or ^C still stops the cluster

  # munge with its own key and socket: the system's munged and /etc/munge are never used.
  mkdir -p "$W/munge" "$W/state" "$RUN/spool"
  chmod 700 "$W/munge"
  dd if=/dev/urandom of="$W/munge/munge.key" bs=1024 count=1 status=none
  chmod 400 "$W/munge/munge.key"
  munged --foreground --force --key-file="$W/munge/munge.key" --socket="$RUN/munge.socket" \
      --pid-file="$W/munge/munged.pid" --log-file="$W/munge/munged.log" --seed-file="$W/munge/seed" 2>"$W/munge/stderr" &
  PIDS+=($!)
  for _ in $(seq 50); do [ -S "$RUN/munge.socket" ] && break; sleep 0.1; done
  [ -S "$RUN/munge.socket" ] || { cat "$W/munge/stderr" "$W/munge/munged.log" 2>/dev/null; fail "munged did not start"; }

  cat >"$W/slurm.conf" <<EOF
ClusterName=envmaptest
SlurmctldHost=$host(127.0.0.1)
SlurmctldPort=$port
SlurmdPort=$((port + 1))
SlurmUser=$(id -un)
AuthType=auth/munge
AuthInfo=socket=$RUN/munge.socket
CredType=cred/munge
StateSaveLocation=$W/state
SlurmdSpoolDir=$RUN/spool
SlurmctldPidFile=$W/slurmctld.pid
SlurmdPidFile=$W/slurmd.pid
SlurmctldLogFile=$W/slurmctld.log
SlurmdLogFile=$W/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerType=sched/builtin
JobRequeue=1
ReturnToService=2
MpiDefault=none
SlurmdParameters=config_overrides
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
NodeName=$host NodeAddr=127.0.0.1 CPUs=2 State=UNKNOWN
PartitionName=test Nodes=$host Default=YES MaxTime=10 State=UP
EOF
  export SLURM_CONF="$W/slurm.conf"
  slurmctld -D -i -f "$SLURM_CONF" >"$W/slurmctld.stderr" 2>&1 &
  PIDS+=($!)
  slurmd -D -f "$SLURM_CONF" >"$W/slurmd.stderr" 2>&1 &
  PIDS+=($!)
  local up=0
  for _ in $(seq 100); do
    if sinfo -h -o %t 2>/dev/null | grep -qE '^(idle|mix|alloc)'; then up=1; break; fi
    sleep 0.2
  done
  [ $up = 1 ] || { tail -5 "$W"/slurmctld.log "$W"/slurmd.log "$W"/*.stderr 2>/dev/null; fail "the Slurm node did not come up"; }

  "$RT" render "$W/scene.json" --spp $spp --seed 1 --threads 2 --out "$W/oneshot.exr" 2>/dev/null

  # The README's array script (shards of this tiny render; --checkpoint every $every s). The log
  # is appended to, so that a requeued task's attempts are both in it.
  cat >"$W/shards.sbatch" <<EOF
#!/bin/bash
#SBATCH --array=0-$((shards - 1)) --cpus-per-task=1 --time=00:05:00 --requeue
#SBATCH --output=$W/task_%a.log --open-mode=append --chdir=$W
R=""; [ -f shards/s\$SLURM_ARRAY_TASK_ID.exr.accum ] && R=--resume
echo "start \$SLURM_ARRAY_TASK_ID \${R:-fresh}"
"$RT" render scene.json --spp $spp --seed 1 --threads \$SLURM_CPUS_PER_TASK \\
    --shard \$SLURM_ARRAY_TASK_ID/$shards --out shards/s\$SLURM_ARRAY_TASK_ID.exr --checkpoint $every \$R \
    --json shards/s\$SLURM_ARRAY_TASK_ID.json
EOF
  JOB="$(sbatch --parsable "$W/shards.sbatch")"
  JOB="${JOB%%;*}"
  # True while the array has tasks left, and also when squeue itself fails (a busy controller on a
  # loaded machine): an empty answer from a failed query is not "finished".
  array_left() { local out; out="$(squeue -h -j "$JOB" -o %i 2>/dev/null)" || return 0; [ -n "$out" ]; }
  # Kill task 1 mid-way: once its checkpoint holds a third of its samples and while it still runs,
  # requeue it (Slurm kills it and runs it again; the script then resumes from the checkpoint).
  local victim=1 requeued=0 state="" progress
  for _ in $(seq 3000); do
    state="$(squeue -h -j "${JOB}_$victim" -o %t 2>/dev/null)" || { sleep 0.05; continue; }  # a failed query says nothing
    # The checkpoint's header (rt-reference/film.cpp): first, end and done samples at byte 48.
    progress="$(od -An -t u8 -j 48 -N 24 "$W/shards/s$victim.exr.accum" 2>/dev/null || true)"
    if [ "$state" = R ] && [ -n "$progress" ] && awk -v p="$progress" 'BEGIN { split(p, a, " "); exit !(3 * a[3] >= a[2] - a[1]) }'; then
      # Suspended first (SIGSTOP), so that it cannot finish on a loaded machine while Slurm gets
      # round to the kill (one CI run saw the first run end before it: 0 rays on the resumed run).
      scontrol suspend "${JOB}_$victim" || echo "slurm: scontrol suspend failed; requeueing the running task" >&2
      scontrol requeue "${JOB}_$victim" && requeued=1
      break
    fi
    [ -n "$state" ] || break  # it ended
    sleep 0.05
  done
  [ $requeued = 1 ] || fail "task $victim was never seen running with a third of its samples checkpointed (state '$state', checkpoint '$progress')"
  # A requeued job waits for its begin time; let it start again at once.
  for _ in $(seq 50); do
    scontrol release "${JOB}_$victim" >/dev/null 2>&1 || true
    scontrol update JobId="${JOB}_$victim" StartTime=now >/dev/null 2>&1 || true
    grep -q "start $victim --resume" "$W/task_$victim.log" 2>/dev/null && break
    sleep 0.2
  done
  # Wait for the whole array.
  for _ in $(seq 600); do
    array_left || break
    sleep 0.2
  done
  ! array_left || fail "the array did not finish: $(squeue -j "$JOB" 2>&1)"
  grep -q "start $victim fresh" "$W/task_$victim.log" && grep -q "start $victim --resume" "$W/task_$victim.log" ||
    { cat "$W"/task_*.log; fail "task $victim did not run fresh and then resumed"; }
  # Mid-way: the resumed run traced rays (the first was killed before the end) but fewer than an
  # uninterrupted shard (it went on from a checkpoint). --json counts the rays of its own run.
  local rays_resumed rays_whole
  rays_resumed="$(grep -o '"rays": *[0-9]*' "$W/shards/s$victim.json" | grep -o '[0-9]*$')"
  rays_whole="$(grep -o '"rays": *[0-9]*' "$W/shards/s0.json" | grep -o '[0-9]*$')"
  [ "$rays_resumed" -gt 0 ] && [ "$rays_resumed" -lt $((rays_whole * 9 / 10)) ] ||
    fail "task $victim's resumed run traced $rays_resumed rays, an uninterrupted shard $rays_whole: not killed mid-way"
  "$RT" merge "$W"/shards/s*.exr --out "$W/merged.exr" 2>"$W/merge.log" || { cat "$W/merge.log" "$W"/task_*.log; fail "merge failed"; }
  same_image "$W/oneshot.exr" "$W/merged.exr"
  echo "slurm: array of $shards shards, task $victim requeued mid-way ($rays_resumed of ~$rays_whole rays left) and resumed; merge bit-identical to the one-shot render"
}

case "$MODE" in
  parallel) run_parallel ;;
  slurm) run_slurm ;;
  *) echo "usage: $0 parallel|slurm BIN_DIR SOURCE_DIR WORK_DIR" >&2; exit 2 ;;
esac
