#!/usr/bin/env bash
# The first comparison (results/comparison/): every learning method on an equal wall-clock budget, the floors
# and ceilings, then `cg-agent compare`. Two runs at a time (one core each on a 2-core box).
#
#   bash benchmarks/run_comparison.sh [MINUTES] [AII_SEEDS] [HCT_SEEDS] [OUT_ROOT]
#   defaults: 12 "0 1 2" "0 1" runs/comparison   (about 3 hours on a 2-core box)
#
# Each learning run is `cg-agent train|baseline ... --minutes MINUTES`; a killed run can be finished with the
# same command plus --resume.
set -euo pipefail
MINUTES=${1-12}
AII_SEEDS=${2-0 1 2}
HCT_SEEDS=${3-0 1}
ROOT=${4-runs/comparison}
jobs=()
add() {  # env seeds
  for s in $2; do
    jobs+=("train --env $1 --seed $s --minutes $MINUTES --run-dir $ROOT/$1/cg_marl/seed$s --no-progress")
    for m in ippo ippo_independent mappo; do
      jobs+=("baseline $m --env $1 --seed $s --minutes $MINUTES --run-dir $ROOT/$1/$m/seed$s --no-progress")
    done
  done
}
add aii "$AII_SEEDS"
add hct "$HCT_SEEDS"
printf '%s\n' "${jobs[@]}" | xargs -P 2 -I{} sh -c 'cg-agent {} > /dev/null'
for env in aii hct; do
  for m in random random_cg; do
    for s in 0 1 2; do cg-agent baseline $m --env $env --seed $s --run-dir $ROOT/$env/$m/seed$s > /dev/null; done
  done
  for m in scripted scripted_cg; do cg-agent baseline $m --env $env --run-dir $ROOT/$env/$m/seed0 > /dev/null; done
done
cg-agent compare $ROOT/*/*/seed* --out $ROOT/compare
