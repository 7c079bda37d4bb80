#!/bin/sh
# Regenerate the shipped synthetic data files exactly (fixed seeds; see data/README.md).
# Run from anywhere: sh data/regenerate.sh   (CALIB=/path/to/calib to use another calib)
# tests/functional/test_synth_cli.py runs the hexadecane.csv line and compares the result
# with the shipped file; keep each command on one line.
set -eu
cd "$(dirname "$0")/.."
CALIB=${CALIB:-calib}

$CALIB synth vc_table --model II --k-range "300 N/m" "60 kN/m" 12 --direction up --noise 0.03 --seed 17 --lubricant hexadecane --temperature "17 degC" --out data/hexadecane.csv
$CALIB synth stop_start --model II --k "3.5 kN/m" --V "0.5 um/s" --stop-range "0.5 s" "200 s" 16 --noise "0.47 mN" --seed 18 --lubricant hexadecane --temperature "17 degC" --out data/hexadecane_stopstart.csv
$CALIB synth trace --model II --k "3.5 kN/m" --drive "0.30 um/s:600 s,0.34 um/s:600 s,0.38 um/s:600 s,0.42 um/s:600 s" --dt "0.2 s" --start rest --noise "0.05 mN" --seed 19 --lubricant hexadecane --temperature "17 degC" --out data/hexadecane_trace.csv
