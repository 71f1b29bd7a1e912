#!/usr/bin/env bash
# The comparison (results/comparison/): every learning method on an equal wall-clock budget, the floors and
# ceilings, then `cg-agent compare`. Two runs at a time (one core each on a 2-core box).
#
#   bash benchmarks/run_comparison.sh [MINUTES] [AII_SEEDS] [HCT_SEEDS] [OUT_ROOT]
#   defaults: 12 "0 1 2 3 4" "0 1 2 3 4" runs/comparison   (40 learning runs: about 4 hours on a 2-core box)
#   the first comparison (committed in results/comparison/) was: 12 "0 1 2" "0 1"
#
# Each learning run is `cg-agent train|baseline ... --minutes MINUTES`. Rerunning the same command carries on
# where a killed one stopped: finished runs are skipped, interrupted or unfinished ones are resumed from their
# checkpoint (`--resume`), so the comparison can span several sessions; a run killed before its first checkpoint
# is moved aside (SEED_DIR becomes dead-start-SEED_DIR-DATE beside it, which compare does not pick up) and started
# again.
set -euo pipefail
MINUTES=${1-12}
AII_SEEDS=${2-0 1 2 3 4}
HCT_SEEDS=${3-0 1 2 3 4}
ROOT=${4-runs/comparison}
jobs=()
add_job() {  # run_dir command...: skip a finished run, resume a started one, else start it
  local dir=$1; shift
  if [ -f "$dir/summary.json" ] && ! grep -q '"interrupted"' "$dir/summary.json"; then
    return
  elif [ -d "$dir/checkpoints/latest" ]; then
    jobs+=("train --resume --run-dir $dir --minutes $MINUTES --no-progress")
  else
    # a start killed (SIGKILL, power) before its first checkpoint leaves files but nothing to resume: keep them
    # beside the run, not in its way; a live trainer's lock (flock on RUN/.lock) makes flock -n fail, and then
    # the fresh start below is refused with the holder's pid instead
    if [ -d "$dir" ] && [ -n "$(ls -A "$dir")" ] && flock -n "$dir/.lock" true; then
      mv "$dir" "$(dirname "$dir")/dead-start-$(basename "$dir")-$(date +%Y%m%d-%H%M%S)"
    fi
    jobs+=("$* --seed ${dir##*seed} --minutes $MINUTES --run-dir $dir --no-progress")
  fi
}
add() {  # env seeds
  for s in $2; do
    add_job "$ROOT/$1/cg_marl/seed$s" train --env "$1"
    for m in ippo ippo_independent mappo; do
      add_job "$ROOT/$1/$m/seed$s" baseline "$m" --env "$1"
    done
  done
}
add aii "$AII_SEEDS"
add hct "$HCT_SEEDS"
if [ ${#jobs[@]} -gt 0 ]; then
  printf '%s\n' "${jobs[@]}" | xargs -P 2 -I{} sh -c 'cg-agent {} > /dev/null'
fi
for env in aii hct; do
  for m in random random_cg; do
    for s in 0 1 2; do
      [ -f "$ROOT/$env/$m/seed$s/summary.json" ] || cg-agent baseline $m --env $env --seed $s --run-dir $ROOT/$env/$m/seed$s > /dev/null
    done
  done
  for m in scripted scripted_cg; do
    [ -f "$ROOT/$env/$m/seed0/summary.json" ] || cg-agent baseline $m --env $env --run-dir $ROOT/$env/$m/seed0 > /dev/null
  done
done
cg-agent compare $ROOT/*/*/seed* --out $ROOT/compare
