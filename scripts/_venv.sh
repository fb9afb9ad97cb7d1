# Sourced by scripts/test and scripts/suite: make (or reuse) the virtual
# environment named by $VENV (default .venv) with the project installed, with the
# extras named by $QOLO_EXTRAS (default test,study; .ci/run installs every extra it
# uses in this one step).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
VENV="${VENV:-.venv}"
PY="${PYTHON:-python3}"
EXTRAS="${QOLO_EXTRAS:-test,study}"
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
  # --no-compile: a module's bytecode is written when it is first imported, not every
  # module of every package at install (most of ray's, mypy's and the docs' are never
  # imported by a test); scripts/vm-socketcan compiles what its read-only guest imports
  "$VENV/bin/python" -m pip install --quiet --disable-pip-version-check --no-compile \
    -e ".[$EXTRAS]"
  { tr ',' '\n' <<<"$EXTRAS"; cat "$stamp" 2>/dev/null || true; } | sort -u >"$stamp.new"
  mv "$stamp.new" "$stamp"
fi
