#!/bin/bash
# The paper-scale campaign's queue (Hilton & Tordesillas 2013; README "Campaign"), reference engine, one thread
# per job and WORKERS jobs at once (default: one per core — two single-thread jobs side by side keep 0.95 of
# their speed each on the 2-core machine, one 2-thread job 0.76: README "Performance"), adaptive run length to
# a 3 % interval, checkpoints every 2 minutes.  Resumable: rerun it after a kill or in a later session with the
# same OUT and finished jobs load from OUT, a killed one resumes from its checkpoint; on a new machine the jobs
# that the results store already holds (same drag scene, set-up and options, any kernel) are taken from it —
# only where the beds settle again bit for bit (results/campaign/README.md, "Beds and machines"); the store's
# beds so far do not with the current code: there run the missing points by name instead of this queue.
# Then: .venv/bin/dragbench store add OUT/<preset> && .venv/bin/dragbench report --store results/campaign
#
#   [WORKERS=N] scripts/campaign.sh [OUT]        (default OUT: dragbench-out/campaign)
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${1:-dragbench-out/campaign}
export NUMBA_NUM_THREADS=${NUMBA_NUM_THREADS:-1}
WORKERS=${WORKERS:-$(nproc)}
run() {  # preset, Froude numbers, friction angle
  echo "=== $(date -u +%FT%TZ) $1 Fr=$2 θ=$3 ($(git log --oneline -1 2>/dev/null || echo no git))"
  .venv/bin/dragbench drag --preset "$1" --engines reference --radii 0.1 --froude "$2" --friction "$3" \
      --target-ci 0.03 --checkpoint-every 120 --out "$OUT/$1" --workers "$WORKERS" --json \
      --skip-stored results/campaign
}
# the paper-scale curves first (the campaign's point; θ-major order within a call), then the finite-size
# study's smaller beds (θ = 15°; Fr = 0.5, 1, 2 are what the size table needs)
run paper 1,2,0.5,0.25,0.75,1.5,3,4 15,0
run paper-small 1,2,0.5 15
run paper-half 1,2,0.5,3,4,0.25,0.75,1.5 15
