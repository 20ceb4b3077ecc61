#!/usr/bin/env bash
# One-shot set-up on a fresh Debian/Ubuntu machine: engines from apt, dragbench into .venv.
# --cluster-test: also Slurm and munge from apt, for tests/validation/drag/test_slurm.py (scripts/slurm_single_node.sh)
set -euo pipefail
cd "$(dirname "$0")/.."
CLUSTER_TEST=0
for arg in "$@"; do
  case "$arg" in
    --cluster-test) CLUSTER_TEST=1 ;;
    *) echo "setup: unknown option '$arg' (allowed: --cluster-test)" >&2; exit 2 ;;
  esac
done
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
need=""
command -v yade >/dev/null 2>&1 || need="$need yade"
command -v liggghts >/dev/null 2>&1 || need="$need liggghts"
# Debian package lammps (29 Sep 2021 update 2, with the GRANULAR package) installs the binary lmp
command -v lmp >/dev/null 2>&1 || need="$need lammps"
command -v mpirun >/dev/null 2>&1 || need="$need openmpi-bin"
if [ -n "$need" ]; then
  echo "setup: installing$need with apt" >&2
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq $need >/dev/null
fi
if [ "$CLUSTER_TEST" -eq 1 ]; then
  $SUDO ./scripts/slurm_single_node.sh install
fi
PY="${PYTHON:-python3}"
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
.venv/bin/python -m pip install -q --upgrade pip >/dev/null 2>&1 || true
.venv/bin/python -m pip install -q -e ".[test,distributed,parquet]"
# compile the reference engine's kernels for the main job, collide and the tests into Numba's on-disk
# cache, so the first run starts at once instead of compiling silently (see reference_engine/warmup.py)
echo "setup: compiling reference-engine kernels (a few minutes, once)" >&2
.venv/bin/python -m reference_engine.warmup
echo "setup: done (.venv ready; yade: $(command -v yade), liggghts: $(command -v liggghts), lammps: $(command -v lmp))" >&2
