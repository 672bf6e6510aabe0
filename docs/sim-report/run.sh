#!/usr/bin/env bash
# Regenerates the figures of docs/sim-report.md (each run's JSON next to its CSV in OUTDIR).
# Usage: docs/sim-report/run.sh PATH/TO/gimbal-bench OUTDIR
set -euo pipefail
B=$1; O=$2; mkdir -p "$O"
T61F='fopid:kp=0.6395,ki=19.6296,lambda=-0.9799,method=muir,order=5'
T61I='pi:kp=0.6562,ki=19.998'
T62F='fopid:kp=0.4141,ki=14.5674,lambda=-0.9481,method=muir,order=5'
T62I='pi:kp=0.4111,ki=19.9922'
T74F='fopid:kp=0.11,ki=50,lambda=-0.9,method=muir,order=5'
T74I='pi:kp=0.12,ki=5'
T75F='fopid:kp=0.18,ki=40,lambda=-0.9,method=muir,order=5'
T75I='pi:kp=0.13,ki=30'
sim() { local name=$1; shift; "$B" sim "$@" --seed 1 --json --force --out "$O/$name.csv" > "$O/$name.json"; }
# 1. Speed step of 10 deg/s at t = 0.1 s: default record (to t = 1.6 s) and a long one (to t = 6 s).
for c in T61F T61I T74F T74I; do
  sim "step_traverse_$c" --axis traverse --scenario step --step 10 --controller "${!c}"
  sim "steplong_traverse_$c" --axis traverse --scenario step --step 10 --duration 6 --controller "${!c}"
done
for c in T62F T62I T75F T75I; do
  sim "step_elevation_$c" --axis elevation --scenario step --step 10 --controller "${!c}"
  sim "steplong_elevation_$c" --axis elevation --scenario step --step 10 --duration 6 --controller "${!c}"
done
# 2. Stabilization under table 7.6 base motion (20 s), hardware gains of tables 7.4/7.5.
for p in all yaw; do for c in T74F T74I; do sim "stab_traverse_${p}_$c" --axis traverse --scenario stewart --stewart $p --controller "${!c}"; done; done
for p in all pitch; do for c in T75F T75I; do sim "stab_elevation_${p}_$c" --axis elevation --scenario stewart --stewart $p --controller "${!c}"; done; done
# 3. Disturbance rejection: 1 Nm torque sine, zero speed demand, 5 s, gains of tables 6.1/6.2.
for f in 5 10 20 30 40; do
  for c in T61F T61I; do sim "dist_traverse_${f}_$c" --axis traverse --scenario disturbance --disturbance freq=$f,amplitude=1 --controller "${!c}"; done
  for c in T62F T62I; do sim "dist_elevation_${f}_$c" --axis elevation --scenario disturbance --disturbance freq=$f,amplitude=1 --controller "${!c}"; done
done
