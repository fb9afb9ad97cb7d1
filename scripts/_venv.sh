# Sourced by scripts/test and scripts/suite: make (or reuse) the virtual
# environment named by $VENV (default .venv) with the project installed, with the
# extras named by $QOLO_EXTRAS (default test,study; .ci/run installs every extra it
# uses in this one step).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
VENV="${VENV:-.venv}"
PY="${PYTHON:-python3}"
EXTRAS="${QOLO_EXTRAS:-test,study}"
UV_REQUIREMENT="uv>=0.9,<0.14"   # the installer (not a dependency of the package)
if [ ! -x "$VENV/bin/python" ]; then
  echo "creating virtual environment $VENV" >&2
  "$PY" -m venv "$VENV"
fi
stamp="$VENV/.qolo-hil-installed"   # the extras installed, one a line
missing=""
for extra in ${EXTRAS//,/ }; do
  grep -qx "$extra" "$stamp" 2>/dev/null || missing=1
done
if [ -n "$missing" ] || [ pyproject.toml -nt "$stamp" ]; then
  # uv resolves and installs pyproject.toml's ranges as pip does, in seconds (pip took
  # 80 s of CI's critical path for every extra): it is put into the environment by its
  # pip first. Without bytecode (uv's default, pip's --no-compile): a module's is written
  # when it is first imported, not every module of every package at install (most of
  # ray's, mypy's and the docs' are never imported by a test); scripts/vm-socketcan
  # compiles what its read-only guest imports.
  if [ ! -x "$VENV/bin/uv" ]; then
    "$VENV/bin/python" -m pip install --quiet --disable-pip-version-check "$UV_REQUIREMENT"
  fi
  UV_LINK_MODE=copy "$VENV/bin/uv" pip install --quiet --python "$VENV/bin/python" \
    -e ".[$EXTRAS]"
  { tr ',' '\n' <<<"$EXTRAS"; cat "$stamp" 2>/dev/null || true; } | sort -u >"$stamp.new"
  mv "$stamp.new" "$stamp"
fi
