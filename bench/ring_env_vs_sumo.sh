#!/usr/bin/env bash
# The 22-car ring as an RL environment: SUMO through TraCI, SUMO through libsumo and stopgo's
# Gymnasium environment (gym.make, bare, and the 1000-ring vector form), steps per second of
# each side by side (bench/ring_env_vs_sumo.py; its --help lists the options).
#   PYTHON=/path/to/venv/bin/python bench/ring_env_vs_sumo.sh [--steps N] [--repeats K] [--skip-sumo]
# PYTHON (default python3) must import stopgo and gymnasium; libsumo, when wanted, comes from
# the same interpreter or from SUMO_PYTHON. SUMO pieces that are missing are skipped:
#   apt-get install -y sumo sumo-tools       # sumo, netconvert, the traci module
#   "$PYTHON" -m pip install eclipse-sumo libsumo
set -euo pipefail
cd "$(dirname "$0")/.."
: "${SUMO_HOME:=/usr/share/sumo}"
export SUMO_HOME
exec "${PYTHON:-python3}" bench/ring_env_vs_sumo.py "$@"
