#!/usr/bin/env bash
# README command 1: set up, build, and run the demo (tumble-demo): the predictor node
# forecasting a recorded flight's termination, with the results in results/.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")"
# shellcheck source=scripts/setup_env.sh
source scripts/setup_env.sh

mkdir -p results
export MPLBACKEND="${MPLBACKEND:-Agg}" # no display needed for the figures

# The product end to end: the predictor node, the bundled recorded ascent replayed into it at
# 5x real time on the bag's clock, its outputs recorded; results/ gets the output bag,
# forecast.geojson, forecast.png, forecast.html (the offline map page) and summary.txt with the
# alarm state and Ec (see tumble_ros/cli/demo.py).
tumble-demo --out results
