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
  "$VENV/bin/python" -m pip install --quiet --disable-pip-version-check -e ".[$EXTRAS]"
  { tr ',' '\n' <<<"$EXTRAS"; cat "$stamp" 2>/dev/null || true; } | sort -u >"$stamp.new"
  mv "$stamp.new" "$stamp"
fi
