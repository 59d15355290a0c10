#!/usr/bin/env bash
# Reproduce the paper's experiments end to end: assets -> templates -> train-teacher (GRIT, RDG, GraspXL,
# without BPS; naive sum, RDG* and GraspXL* at a w_mimic sweep) -> distill -> plan -> eval (Fig. 4,
# Table I, Fig. 5, Table II) -> report.md beside the paper's numbers. Every stage skips work whose
# inputs are unchanged, so rerunning after a failure or Ctrl-C redoes nothing that finished.
#
#   pipelines/paper.sh --scale tiny|small|full [--out DIR] [--robocasa-registry FILE] [--planner BACKEND]
#
# tiny: 2 YCB objects, 4 grasp types, a few PPO iterations on 16 CPU worlds (minutes, CI);
# small: the 30 YCB objects on one GPU, minutes per run; full: the paper's budget (hours on a GPU).
usage() { sed -n '2,10p' "$0" | sed 's/^# \{0,1\}//'; }
SCALE=tiny OUT_DIR="" REGISTRY="" PLANNER=auto
while [ $# -gt 0 ]; do
  case "$1" in
    --scale) SCALE="${2:?--scale needs tiny, small or full}"; shift 2 ;;
    --out) OUT_DIR="${2:?--out needs a folder}"; shift 2 ;;
    --robocasa-registry) REGISTRY="${2:?--robocasa-registry needs a file}"; shift 2 ;;
    --planner) PLANNER="${2:?--planner needs auto, offline, gemini or openai}"; shift 2 ;;
    -h|--help) usage; exit 0 ;;
    *) echo "paper.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done
case "$SCALE" in tiny|small|full) ;; *) echo "paper.sh: --scale $SCALE is not tiny, small or full" >&2; exit 2 ;; esac
# Resolve the user's paths against their working directory before _env.sh changes it.
if [ -n "$OUT_DIR" ]; then mkdir -p "$OUT_DIR" && OUT_DIR="$(cd "$OUT_DIR" && pwd)"; fi
if [ -n "$REGISTRY" ]; then
  [ -f "$REGISTRY" ] || { echo "paper.sh: --robocasa-registry $REGISTRY does not exist" >&2; exit 2; }
  REGISTRY="$(cd "$(dirname "$REGISTRY")" && pwd)/$(basename "$REGISTRY")"
fi
source "$(dirname "$0")/_env.sh"
export GRIT_HOME="${OUT_DIR:-$ROOT/runs/paper-$SCALE}"
export PATH="$VENV/bin:$PATH"
mkdir -p "$GRIT_HOME/logs"
cd "$GRIT_HOME"

# ------------------------------------------------------------------ per-scale budget
TRAIN_SET=ycb EVAL_SET=heldout FIXED=large_diameter
case "$SCALE" in
  tiny)
    TRAIN_ONLY=(--only 013_apple --only 005_tomato_soup_can)
    EVAL_ONLY=(--only orange --only screwdriver --only bottle)
    TRAIN_SET=ycb-tiny TAX=large_diameter,power_sphere,tripod,tip_pinch
    DEV=(--device cpu --backend cpu) ITERS=4 TEACHER=(--num-envs 16 --set ppo.num_steps_per_env=16)
    STUDENT=(--num-envs 16 --bc-iterations 2 --rl-iterations 1 --set final_check=false)
    PROTOCOL=(--set protocol.directions=2 --set protocol.trials=1) W_MIMIC=(1.0) ;;
  small)
    TRAIN_ONLY=() EVAL_ONLY=() TAX=all DEV=()
    ITERS=300 TEACHER=(--num-envs 4096)
    STUDENT=(--num-envs 4096 --bc-iterations 100 --rl-iterations 100)
    PROTOCOL=(--set protocol.trials=10) W_MIMIC=(0.1 0.5 1.0 2.0) ;;
  full)
    TRAIN_ONLY=() EVAL_ONLY=() TAX=all DEV=() ITERS=1500 TEACHER=(--num-envs 4096) STUDENT=()
    PROTOCOL=() W_MIMIC=(0.1 0.5 1.0 2.0) ;;
esac

# ------------------------------------------------------------------ command log
# Every command goes to commands.tsv (step, seconds, exit status, command); its JSON result to logs/.
LOG="$GRIT_HOME/commands.tsv"
printf 'step\tseconds\tstatus\tcommand\n' >"$LOG"
N=0 TRY=0
step() {  # step NAME grit ARGS...: run one stage, log it, keep its --json result
  local name="$1"; shift
  N=$((N + 1))
  local tag; tag="$(printf '%02d' "$N")_$name"
  local cmd; cmd="$(printf '%q ' "$@")"
  echo "== [$tag] ${cmd% }" >&2
  local t0=$SECONDS rc=0
  "$@" --json >"logs/$tag.json" 2> >(tee "logs/$tag.log" >&2) || rc=$?
  printf '%s\t%s\t%s\t%s\n' "$tag" "$((SECONDS - t0))" "$rc" "${cmd% }" >>"$LOG"
  if [ "$rc" -ne 0 ] && [ "$TRY" = 1 ]; then return "$rc"; fi
  if [ "$rc" -ne 0 ]; then
    echo "paper.sh: step $tag failed (exit $rc); fix it and rerun: finished steps are skipped" >&2
    exit "$rc"
  fi
}

grit info --json >"logs/info.json"

# ------------------------------------------------------------------ assets
YCB_DIR="$(realpath -m "${SHARED:-$ROOT/../shared}/data/ycb")"
if [ -f "$YCB_DIR/manifest.json" ]; then
  step assets-train grit assets --from "$YCB_DIR" --name "$TRAIN_SET" "${TRAIN_ONLY[@]}"
else
  step assets-train grit assets --source ycb --name "$TRAIN_SET" "${TRAIN_ONLY[@]}"
fi
EVAL_KIND=heldout
robocasa_ok=1
if [ -n "$REGISTRY" ]; then
  TRY=1
  step assets-robocasa grit assets --source objaverse --subset robocasa --registry "$REGISTRY" \
    --name robocasa || robocasa_ok=0
  TRY=0
fi
if [ -n "$REGISTRY" ] && [ "$robocasa_ok" = 1 ]; then
  EVAL_SET=robocasa EVAL_KIND=robocasa
else
  [ -n "$REGISTRY" ] && echo "paper.sh: RoboCasa objects could not be built: using the held-out set" >&2
  step assets-heldout grit assets --name heldout "${EVAL_ONLY[@]}"
fi
echo "$EVAL_KIND" >"logs/eval_set"

step templates grit templates

# ------------------------------------------------------------------ teachers
iterations_left() {  # iterations_left RUN: what an interrupted run still has to train (empty: none)
  python - "$1/manifest.json" "$ITERS" <<'PY'
import json, sys
try:
    done = int(json.load(open(sys.argv[1]))["extra"]["iterations"])
except (OSError, ValueError, KeyError):
    sys.exit()
if done < int(sys.argv[2]):
    print(int(sys.argv[2]) - done)
PY
}
train() {  # train NAME ARGS...: a new run, or the rest of an interrupted one (--resume)
  local name="$1"; shift
  local args=(--objects "$TRAIN_SET" --taxonomy "$TAX" "${DEV[@]}" "${TEACHER[@]}" "$@")
  local left; left="$(iterations_left "runs/$name")"
  if [ -n "$left" ]; then
    step "teacher-$name" grit train-teacher --resume "runs/$name" --iterations "$left" "${args[@]}"
  else
    step "teacher-$name" grit train-teacher --name "$name" --iterations "$ITERS" "${args[@]}"
  fi
}
train grit --reward grit
# Fig. 4: the baselines as published, their own observation (no grasp type) and reward
train rdg --reward rdg --obs rdg
train graspxl --reward graspxl --obs graspxl
train no-bps --reward grit --no-bps
# Fig. 5: the additive formulations at each w_mimic; RDG* and GraspXL* retrained with GRIT's
# observation (the taxonomy condition) and + w_mimic * alpha_mimic, as the paper's asterisk says
for w in "${W_MIMIC[@]}"; do
  train "naive-sum-w$w" --reward naive-sum --w-mimic "$w"
  train "rdg-mimic-w$w" --reward rdg --w-mimic "$w"
  train "graspxl-mimic-w$w" --reward graspxl --w-mimic "$w"
done

RESUME=()  # an interrupted student continues (its iteration counts are totals)
if [ -f runs/student/manifest.json ] && ! grep -q '"status": "finished"' runs/student/manifest.json; then
  RESUME=(--resume runs/student)
fi
step distill grit distill --teacher grit --name student "${DEV[@]}" "${STUDENT[@]}" "${RESUME[@]}"

# ------------------------------------------------------------------ plan and evaluation
PLAN_TYPES=()
[ "$TAX" != all ] && PLAN_TYPES=(--taxonomy-set "$TAX")
step plan grit plan --objects "$EVAL_SET" --out "plans/$EVAL_SET" --backend "$PLANNER" \
  --task "pick up the object" "${PLAN_TYPES[@]}"

evaluate() {  # evaluate NAME RUN ARGS...
  local name="$1" run="$2"; shift 2
  step "eval-$name" grit eval "runs/$run" --objects "$EVAL_SET" "${DEV[@]}" "${PROTOCOL[@]}" "$@"
}
evaluate grit-all grit --taxonomy all  # Table I and the oracle
evaluate grit-plan grit --plan "plans/$EVAL_SET"  # Fig. 4's "Ours"
evaluate student-plan student --plan "plans/$EVAL_SET"
evaluate rdg rdg --taxonomy "$FIXED"
evaluate graspxl graspxl --taxonomy "$FIXED"
evaluate no-bps no-bps --taxonomy all
for w in "${W_MIMIC[@]}"; do
  for f in naive-sum rdg-mimic graspxl-mimic; do evaluate "$f-w$w" "$f-w$w" --taxonomy all; done
done

compare() {  # compare NAME EVAL...: grit eval --compare, skipped while newer than every evaluation
  local name="$1"; shift
  local out="compare/$name" e stale=0
  for e in "$@"; do [ "$out/compare.md" -nt "$e/summary.json" ] || stale=1; done
  if [ "$stale" = 0 ]; then
    N=$((N + 1))
    local tag; tag="$(printf '%02d' "$N")_compare-$name"
    echo "== [$tag] $out is newer than its evaluations: skipped" >&2
    echo '{"skipped": true}' >"logs/$tag.json"
    printf '%s\t0\t0\t%s\n' "$tag" "$(printf '%q ' grit eval --compare "$@" --out "$out")" >>"$LOG"
    return
  fi
  step "compare-$name" grit eval --compare "$@" --out "$out"
}
E="$EVAL_SET"
compare fig4 "evals/rdg/${E}_$FIXED" "evals/graspxl/${E}_$FIXED" "evals/grit/${E}_plan" \
  "evals/student/${E}_plan" "evals/grit/${E}_all"
compare table2 "evals/no-bps/${E}_all" "evals/naive-sum-w1.0/${E}_all" "evals/grit/${E}_all"
SWEEP=()
for f in naive-sum rdg-mimic graspxl-mimic; do
  for w in "${W_MIMIC[@]}"; do SWEEP+=("evals/$f-w$w/${E}_all"); done
done
compare fig5 "${SWEEP[@]}" "evals/grit/${E}_all"

# ------------------------------------------------------------------ report
python -m grit_cli.eval.paper_report "$GRIT_HOME" --scale "$SCALE" --eval-set "$EVAL_SET" \
  --eval-kind "$EVAL_KIND" --fixed "$FIXED"
echo "paper.sh ($SCALE) finished: $GRIT_HOME/report.md" >&2
