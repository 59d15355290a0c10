#!/usr/bin/env bash
# Install grit (virtual environment created or reused) and run the main job on the built-in defaults:
# assets -> templates -> train-teacher -> distill -> eval -> plan, at small scale on the CPU.
# Results go to runs/quickstart/ (GRIT_QUICKSTART_OUT to change); rerunning skips finished stages.
source "$(dirname "$0")/_env.sh"
export GRIT_HOME="${GRIT_QUICKSTART_OUT:-$ROOT/runs/quickstart}"
mkdir -p "$GRIT_HOME"
cd "$GRIT_HOME"
export PATH="$VENV/bin:$PATH"
step() { echo "== $*" >&2; }

step "grit info"
grit info --quiet | head -3
step "grit templates: the 30 Feix templates of the Shadow Hand"
grit templates
step "grit assets: four objects of the builtin procedural set, one per shape family"
grit assets --only apple --only soda_can --only cereal_box --only mug --name builtin4
step "grit train-teacher: a few PPO iterations on 16 CPU worlds (a real run wants a GPU)"
grit train-teacher --objects builtin4 --num-envs 16 --iterations 12 --device cpu --name teacher \
  --set ppo.num_steps_per_env=16
step "grit distill: DAgger then PPO for the point-cloud student, exported to ONNX"
grit distill --teacher teacher --num-envs 16 --bc-iterations 3 --rl-iterations 2 --device cpu --name student \
  --set check.directions=1 --set check.trials=1
step "grit plan: offline grasp choice for every object of the set"
grit plan --objects builtin4 --task "pick up the object"
step "grit eval: the protocol at 1 trial per direction, the planner's choices"
grit eval runs/teacher --objects builtin4 --plan plans/builtin4 --set protocol.trials=1 --device cpu \
  --num-envs 16

YCB_DIR="$SHARED/data/ycb"
if [ -f "$YCB_DIR/manifest.json" ]; then
  step "grit eval: the committed example teacher (70 CPU minutes of PPO) on the YCB foam brick, 4 videos"
  grit assets --from "$YCB_DIR" --only 061_foam_brick --name brick --set drop_test=false
  EXAMPLE=(grit eval "$ROOT/docs/examples/teacher_cpu_ycb6_2types" --objects brick --taxonomy power_sphere
    --set protocol.trials=1 --device cpu)
  if ! "${EXAMPLE[@]}" --video 4; then
    echo "(the videos need offscreen OpenGL, MUJOCO_GL=egl or osmesa: evaluating without them)" >&2
    "${EXAMPLE[@]}"
  fi
else
  echo "(no YCB meshes at $YCB_DIR: the example teacher's evaluation is left out)" >&2
fi

echo "quick start finished; results are in $GRIT_HOME:" >&2
echo "  objects/builtin4  taxonomies/shadow_hand  runs/teacher  runs/student  plans/builtin4  evals/" >&2
ls -d "$GRIT_HOME"/evals/*/* 2>/dev/null
