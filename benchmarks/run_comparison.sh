#!/usr/bin/env bash
# The comparison (results/comparison/): every learning method on an equal wall-clock budget, the floors and
# ceilings, then `cg-agent compare`. Two runs at a time (one core each on a 2-core box).
#
#   bash benchmarks/run_comparison.sh [MINUTES] [AII_SEEDS] [HCT_SEEDS] [OUT_ROOT] [RECORDS]
#   defaults: 12 "0 1 2 3 4" "0 1 2 3 4" runs/comparison   (40 learning runs: about 4 hours on a 2-core box)
#   the first comparison (committed in results/comparison/first/, first implementation) was: 12 "0 1 2" "0 1"
#
# RECORDS (optional, e.g. results/comparison/runs) carries the comparison to a fresh machine without checkpoints:
# each run that finishes has its config.json, summary.json, eval.csv and progress.csv copied to
# RECORDS/<env>/<method>/seed<S>/, and runs that OUT_ROOT lacks are first restored from there (a finished run's
# records are all the skip test and `cg-agent compare` read). Commit RECORDS, clone elsewhere, rerun.
# A run is kept only if it is what today's command would make: before anything starts, every finished run (in
# OUT_ROOT or restored from RECORDS) and every run to be resumed goes through `python -m cg_agent.default_check`,
# and the script stops with the list of those whose setting is not their method's default or (finished runs)
# whose budget is not MINUTES, removing again the runs it had just restored from RECORDS (OUT_ROOT as it was).
# When a method's defaults change, start the new comparison in a new OUT_ROOT and RECORDS (the first comparison's
# records are in results/comparison/first/runs). PYTHON (default python3) is the interpreter that has cg_agent.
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
RECORDS=${5-}
PYTHON=${PYTHON-python3}
export ROOT RECORDS
RECORD_FILES="config.json summary.json eval.csv progress.csv"
export RECORD_FILES
finished() {  # run_dir: a summary that records no interruption
  [ -f "$1/summary.json" ] && ! grep -q '"interrupted"' "$1/summary.json"
}
save_records() {  # run_dir: copy a finished run's records to RECORDS (written beside, then moved in)
  local dir=$1 rel dst f
  [ -n "$RECORDS" ] && finished "$dir" || return 0
  rel=${dir#"$ROOT"/}; dst="$RECORDS/$rel"
  rm -rf "$dst.tmp"; mkdir -p "$dst.tmp"
  for f in $RECORD_FILES; do if [ -f "$dir/$f" ]; then cp "$dir/$f" "$dst.tmp/"; fi; done
  rm -rf "$dst"; mv "$dst.tmp" "$dst"
}
restore_records() {  # run_dir: a finished run's records from RECORDS where OUT_ROOT holds nothing yet
  local dir=$1 src f
  [ -n "$RECORDS" ] || return 0
  src="$RECORDS/${dir#"$ROOT"/}"
  finished "$src" || return 0
  if [ -d "$dir" ] && [ -n "$(ls -A "$dir")" ]; then return 0; fi
  mkdir -p "$dir"
  for f in $RECORD_FILES; do if [ -f "$src/$f" ]; then cp "$src/$f" "$dir/"; fi; done
  restored+=("$dir")
}
run_job() {  # "RUN_DIR ARGS...": cg-agent ARGS, then the run's records
  local dir=${1%% *}
  # shellcheck disable=SC2086  # ARGS are words by design (no spaces in paths, as in the job list)
  cg-agent ${1#* } > /dev/null && save_records "$dir"
}
export -f finished save_records run_job
jobs=()
restored=()  # run dirs this invocation filled from RECORDS (removed again if the check below refuses)
done_runs=()  # finished learning runs, checked against today's defaults and MINUTES before anything starts
resumed_runs=()  # checkpointed ones, which resume with their own config: checked against today's defaults
add_job() {  # run_dir command...: skip a finished run, resume a started one, else start it
  local dir=$1; shift
  restore_records "$dir"
  if finished "$dir"; then
    done_runs+=("$dir")
    return
  elif [ -d "$dir/checkpoints/latest" ]; then
    resumed_runs+=("$dir")
    jobs+=("$dir train --resume --run-dir $dir --minutes $MINUTES --no-progress")
  else
    # a start killed (SIGKILL, power) before its first checkpoint leaves files but nothing to resume: keep them
    # beside the run, not in its way; a live trainer's lock (flock on RUN/.lock) makes flock -n fail, and then
    # the fresh start below is refused with the holder's pid instead
    if [ -d "$dir" ] && [ -n "$(ls -A "$dir")" ] && flock -n "$dir/.lock" true; then
      mv "$dir" "$(dirname "$dir")/dead-start-$(basename "$dir")-$(date +%Y%m%d-%H%M%S)"
    fi
    jobs+=("$dir $* --seed ${dir##*seed} --minutes $MINUTES --run-dir $dir --no-progress")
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
floors=()
for env in aii hct; do
  for m in random random_cg; do for s in 0 1 2; do floors+=("$ROOT/$env/$m/seed$s"); done; done
  for m in scripted scripted_cg; do floors+=("$ROOT/$env/$m/seed0"); done
done
done_floors=()
for d in "${floors[@]}"; do
  restore_records "$d"
  if [ -f "$d/summary.json" ]; then done_floors+=("$d"); fi
done
stale=0
if [ ${#done_runs[@]} -gt 0 ]; then "$PYTHON" -m cg_agent.default_check --minutes "$MINUTES" "${done_runs[@]}" || stale=1; fi
if [ ${#resumed_runs[@]} -gt 0 ]; then "$PYTHON" -m cg_agent.default_check "${resumed_runs[@]}" || stale=1; fi
if [ ${#done_floors[@]} -gt 0 ]; then "$PYTHON" -m cg_agent.default_check "${done_floors[@]}" || stale=1; fi
if [ $stale -eq 1 ]; then
  for d in "${restored[@]}"; do rm -rf "$d"; done  # copies made just now; RECORDS keeps the originals
  echo "run_comparison.sh: the runs above are not today's defaults; nothing was started. Use a new" \
       "OUT_ROOT and RECORDS for a new comparison, or move those runs aside to rerun them." >&2
  exit 1
fi
for d in "${done_runs[@]}"; do save_records "$d"; done  # finished before RECORDS was given, or restored from it
if [ ${#jobs[@]} -gt 0 ]; then
  printf '%s\n' "${jobs[@]}" | xargs -P 2 -I{} bash -c 'run_job "$1"' _ {}
fi
for d in "${floors[@]}"; do  # the floors and ceilings (restored above where RECORDS had them)
  rel=${d#"$ROOT"/}; env=${rel%%/*}; m=${rel#*/}; m=${m%%/*}
  case $m in random*) seed=(--seed "${d##*seed}");; *) seed=();; esac  # the scripted ones take no seed
  [ -f "$d/summary.json" ] || cg-agent baseline "$m" --env "$env" "${seed[@]}" --run-dir "$d" > /dev/null
  save_records "$d"
done
cg-agent compare $ROOT/*/*/seed* --out $ROOT/compare
