#!/usr/bin/env bash
# Sensitivity runs of docs/sim-report.md: the same experiments with one model switch changed.
# Usage (from the repository root): docs/sim-report/sensitivity.sh PATH/TO/gimbal-bench OUTDIR
set -euo pipefail
B=$1; O=$2; M=$O/models; mkdir -p "$O" "$M"
# Model variants of the shipped assets: cable coupling off; friction on.
python3 - "$M" <<'PY'
import json, sys
for ax in ("traverse", "elevation"):
    m = json.load(open(f"assets/models/{ax}.json"))
    a = json.loads(json.dumps(m)); a["base_coupling"]["enabled"] = False
    json.dump(a, open(f"{sys.argv[1]}/{ax}_nocable.json", "w"), indent=1)
    b = json.loads(json.dumps(m)); b["friction"]["enabled"] = True
    json.dump(b, open(f"{sys.argv[1]}/{ax}_friction.json", "w"), indent=1)
PY
T61F='fopid:kp=0.6395,ki=19.6296,lambda=-0.9799,method=muir,order=5'
T74F='fopid:kp=0.11,ki=50,lambda=-0.9,method=muir,order=5'
T74I='pi:kp=0.12,ki=5'
T75F='fopid:kp=0.18,ki=40,lambda=-0.9,method=muir,order=5'
T75I='pi:kp=0.13,ki=30'
sim() { local name=$1; shift; "$B" sim "$@" --seed 1 --json --force --out "$O/$name.csv" > "$O/$name.json"; }
# Noise floor: no base motion reaches the traverse with the roll-only preset; elevation with ψ = 0 neither.
for c in T74F T74I; do sim "floor_traverse_$c" --axis traverse --scenario stewart --stewart roll --controller "${!c}"; done
for c in T75F T75I; do sim "floor_elevation_$c" --axis elevation --scenario stewart --stewart roll --controller "${!c}"; done
# Cable coupling off (model files with base_coupling.enabled = false).
sim "nocable_steplong_traverse_T61F" --axis traverse --model "$M/traverse_nocable.json" --scenario step --step 10 --duration 6 --controller "$T61F"
for c in T74F T74I; do sim "nocable_stab_traverse_$c" --axis traverse --model "$M/traverse_nocable.json" --scenario stewart --controller "${!c}"; done
for c in T75F T75I; do sim "nocable_stab_elevation_$c" --axis elevation --model "$M/elevation_nocable.json" --scenario stewart --controller "${!c}"; done
# Friction on (friction.enabled = true, the shipped Coulomb/Stribeck/viscous values).
for c in T74F T74I; do sim "friction_stab_traverse_$c" --axis traverse --model "$M/traverse_friction.json" --scenario stewart --controller "${!c}"; done
for c in T75F T75I; do sim "friction_stab_elevation_$c" --axis elevation --model "$M/elevation_friction.json" --scenario stewart --controller "${!c}"; done
