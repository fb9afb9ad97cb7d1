# Sourced by .ci/run and scripts/ci-static: `step NAME COMMAND...` runs a command and
# prints "ci: NAME took N s (CPU M s, exit R)"; a failure is added to $failed and, unless
# CI_KEEP_GOING=1, ends the calling script with the command's status.
CI_TIMES="$(mktemp)"
failed=""
cpu_s() {  # CPU="CPU seconds (user + system) of this shell's finished children so far"
  times >"$CI_TIMES"   # the builtin, in this shell: a $(...) subshell would count its own
  CPU=$(awk 'NR == 2 { s = 0; for (i = 1; i <= NF; i++) { split($i, t, "m"); s += t[1] * 60 + t[2] }
    print int(s) }' "$CI_TIMES")
}
step() {
  local name="$1" t0 c0 rc=0
  shift
  t0=$(date +%s)
  cpu_s
  c0=$CPU
  "$@" || rc=$?
  cpu_s
  echo "ci: $name took $(( $(date +%s) - t0 )) s (CPU $(( CPU - c0 )) s, exit $rc)" >&2
  if [ "$rc" != 0 ]; then
    failed="$failed${failed:+, }$name"
    [ "${CI_KEEP_GOING:-0}" = 1 ] || exit "$rc"
  fi
}
