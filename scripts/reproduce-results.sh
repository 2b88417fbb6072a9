#!/usr/bin/env bash
# Re-runs every shipped evaluation in results/ from the same seeds and models, into OUT (default
# out/reproduce), with the release binary BIN (default target/release/vpush). Compare with
#   python3 scripts/compare-results.py results OUT
# which checks everything but timings, git revisions and the charts. About an hour and a half on 2 cores, most of it the
# oracle's.
set -euo pipefail
cd "$(dirname "$0")/.."
B=${BIN:-target/release/vpush}
O=${1:-out/reproduce}
mkdir -p "$O"
$B eval views --planners learned,learned-blind,paper,oracle,gmc,rse,random --scenes 100 --fixed-views --out "$O/table1-100"
# The next four predate the rename of the paper's agent from learned to paper: their files call it learned. They
# also predate GMC's corrected footprint bound (git 46a2ed0), so they run with the bound they were made with.
OLD_GMC="--config configs/gmc-footprint-100.toml"
$B eval views --planners paper,gmc,rse,random,paper-blind,oracle --scenes 100 $OLD_GMC --out "$O/eval-learned-100"
$B eval views --planners paper,random,gmc,rse --scenes 50 --seed-start 900000 $OLD_GMC --out "$O/learned-validation-alpha0"
$B eval views --planners paper,random,gmc,rse --scenes 50 --seed-start 900000 --paper-model models/paper-alpha1 $OLD_GMC --out "$O/learned-validation-alpha1"
$B eval views --planners paper,paper-blind,random --scenes 50 --seed-start 900000 --paper-model models/paper-alpha1 $OLD_GMC --out "$O/learned-validation-alpha1-blind"
$B arm reach --samples 10000 --scenes 100 > "$O/arm-reach.json"
# These two predate the lookahead's threshold of forecast gain (git 17ae953).
OLD_LOOKAHEAD="--config configs/lookahead-no-threshold.toml"
$B eval push --pushers random,learned,lookahead,learned+lookahead --push-length-cm 2,5,7,10 --scenes 100 $OLD_LOOKAHEAD --out "$O/push-100"
$B eval push --pushers random,lookahead --planner oracle --scenes 20 $OLD_LOOKAHEAD --out "$O/push-oracle-20"
$B eval push --pushers random,learned,lookahead,learned+lookahead --planner learned --scenes 100 --out "$O/push-learned-100"
$B eval push --pushers lookahead --planner learned --scenes 100 --config configs/lookahead-shorter-pushes.toml --out "$O/push-learned-100-short"
$B eval push --pushers random,lookahead --planner learned --push-length-cm 2,7,10 --scenes 100 --out "$O/push-learned-100-ablation"
$B eval push --pushers lookahead --planner learned --push-length-cm 2 --scenes 100 $OLD_LOOKAHEAD --out "$O/push-learned-100-2cm-no-threshold"
