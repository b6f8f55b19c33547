#!/bin/bash
# Specialists for issue 25: the single-team MAPPO learner on each held-out composition, on each map.
cd /tmp/spec
for map in risman_plaza student_center library; do
for team in f1,f2,f3,f4 f1,f2,i1,i2 f1,h1,h2 f1,i1,i2 h1,h2 i1,i2; do
  out=runs/$map-${team//,/_}
  [ -f $out/DONE ] && continue
  rm -rf $out
  s=$(date +%s.%N)
  nice ./mixrl train --preset mappo --criminal scripted --episodes 8000 --seed 1 --map $map --fleet /tmp/spec/fleet.csv --team $team --threads 1 --out $out > $out.log 2>&1 || { echo "$map $team FAILED" >> status; continue; }
  e=$(date +%s.%N)
  echo "$map,$team,$(echo "$e - $s" | bc)" >> timing.csv
  touch $out/DONE
done; done
touch ALL_DONE
