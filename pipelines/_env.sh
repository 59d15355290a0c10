# Sourced by the pipelines: create or reuse the virtual environment and install grit into it.
# GRIT_VENV picks its folder (default .venv in the project root).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="${GRIT_VENV:-$ROOT/.venv}"
PY="${PYTHON:-python3}"
if [ ! -x "$VENV/bin/python" ]; then
  echo "creating virtual environment $VENV" >&2
  "$PY" -m venv "$VENV"
fi
# shellcheck disable=SC1091
. "$VENV/bin/activate"
stamp="$VENV/.grit-installed"
if [ ! -f "$stamp" ] || [ "$ROOT/pyproject.toml" -nt "$stamp" ]; then
  echo "installing grit and its pinned dependencies into $VENV" >&2
  python -m pip install -q --upgrade pip >&2
  python -m pip install -q -e "$ROOT[dev]" >&2
  touch "$stamp"
fi
# Offline data for tests and the quick start when the shared folder is beside the project.
SHARED="$(realpath -m "${GRIT_SHARED:-$ROOT/../shared}")"
if [ -d "$SHARED/data/menagerie" ] && [ -z "${MENAGERIE_ROOT:-}" ]; then
  export MENAGERIE_ROOT="$SHARED/data/menagerie"
fi
export MUJOCO_GL="${MUJOCO_GL:-egl}"
cd "$ROOT"
