#!/usr/bin/env bash
# The record -> retrain -> replay loop of the README, on system 3, in ./bag_loop_output.
# DDS stays on loopback in a domain of this script's own.
set -euo pipefail
cd "$(dirname "$0")/.."
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-$((1 + $$ % 100))}
export PATH="$PWD/.venv/bin:$PATH" MPLBACKEND=Agg
CFG=config/sin_cos_oscillator.yaml
OUT=bag_loop_output
rm -rf "$OUT" && mkdir -p "$OUT"
P=(--params-file "$CFG" -p qos.reliability:=reliable -p qos.depth:=200)
trap 'kill $(jobs -p) 2>/dev/null || true' EXIT

echo "1. record 60 s of the plant and the observer into $OUT/run1"
observer_node --ros-args "${P[@]}" > "$OUT/observer1.log" 2>&1 &
OBS=$!
bag_recorder -o "$OUT/run1" --ros-args "${P[@]}" > "$OUT/recorder1.log" 2>&1 &
REC=$!
sleep 3
plant_simulator_node --ros-args "${P[@]}" -p simulation.horizon:=60.0 \
  -p simulator.rate_factor:=4.0 -p simulator.wait_for_subscribers:=2 > "$OUT/simulator1.log" 2>&1
sleep 1; kill -INT $REC $OBS; wait $REC $OBS || true
tail -n 1 "$OUT/recorder1.log"

echo "2. retrain the gain network from that bag alone"
nn_smo_train --config "$CFG" --bag "$OUT/run1" --output "$OUT/retrained.pt" \
  --figures "$OUT/figures" --quiet --set training.adam_steps=60 --set training.lbfgs_steps=5

echo "3. record another run (x0 = [-0.6, 0.7]) without the observer"
bag_recorder -o "$OUT/run2" --topics /measured_output /input /true_state \
  --ros-args "${P[@]}" > "$OUT/recorder2.log" 2>&1 &
REC=$!
sleep 3
plant_simulator_node --ros-args "${P[@]}" -p simulation.horizon:=20.0 -p "simulation.x0:=[-0.6, 0.7]" \
  -p simulator.rate_factor:=4.0 -p simulator.wait_for_subscribers:=1 > "$OUT/simulator2.log" 2>&1
sleep 1; kill -INT $REC; wait $REC || true

echo "4. replay it into observer_node with the retrained model, recording the estimates"
observer_node --ros-args "${P[@]}" -p observer.model:="$OUT/retrained.pt" > "$OUT/observer2.log" 2>&1 &
OBS=$!
bag_recorder -o "$OUT/replay" --topics /true_state /estimated_state \
  --ros-args "${P[@]}" > "$OUT/recorder3.log" 2>&1 &
REC=$!
sleep 3
bag_player "$OUT/run2" --topics /measured_output /true_state --wait-for-subscribers 1 \
  --ros-args "${P[@]}" > "$OUT/player.log" 2>&1
sleep 1; kill -INT $REC $OBS; wait $REC $OBS || true

python - "$OUT/replay" <<'PY'
import sys
import numpy as np
from nn_smo_ros.bag import BagReader
from nn_smo_ros.bag.measurements import read_named_vectors
reader = BagReader([sys.argv[1]])
x = read_named_vectors(reader, "/true_state", ["x1", "x2"])
e = read_named_vectors(reader, "/estimated_state", ["x1", "x2"])
common, ix, ie = np.intersect1d(np.round(x.t, 6), np.round(e.t, 6), return_indices=True)
err = np.linalg.norm(x.values[ix] - e.values[ie], axis=1)
t = common - common[0]
print(f"replay: {common.size} estimates; error norm {err[0]:.3f} at the start, "
      f"max {err[t >= 10].max():.4f} from t = 10 s on, {err[-1]:.2e} at the end")
PY
