#!/bin/bash
# Specialists for the held-out robot type (issue 25): the single-team MAPPO learner on
# each owl composition, on each map, with the owl data directory (docs/generalist/owl).
# Usage: owl-specialists.sh MIXRL_BINARY OUT_DIR
set -u
bin=$1; out=$2; data=$(cd "$(dirname "$0")/owl" && pwd)
mkdir -p "$out/runs"
for map in risman_plaza student_center library; do
for team in o1,o2 o1,i1 o1,f1,i1 o1,o2,h1; do
  run=$out/runs/$map-${team//,/_}
  [ -f "$run/DONE" ] && continue
  rm -rf "$run"
  s=$(date +%s.%N)
  nice "$bin" train --preset mappo --criminal scripted --episodes 8000 --seed 1 --map "$map" \
    --data-dir "$data" --fleet owl --team "$team" --threads 1 --out "$run" > "$run.log" 2>&1 \
    || { echo "$map $team FAILED" >> "$out/status"; continue; }
  e=$(date +%s.%N)
  echo "$map,$team,$(echo "$e - $s" | bc)" >> "$out/timing.csv"
  touch "$run/DONE"
done; done
touch "$out/ALL_DONE"
