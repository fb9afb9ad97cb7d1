# Sourced by scripts/test and scripts/vm-socketcan: bytecode_compile VENV [EXCLUDE_RE]
# compiles the bytecode of the project (firmware_bridge, hil, tests) and of VENV's
# installed packages, but those that match the exclusion (a regular expression on the
# path; by default the packages no test process imports: Ray, the type checker, the
# installers, the docs', mutation testing's libcst). scripts/_venv.sh installs without
# bytecode; a module's is written when it is first imported, which is a write to disk in
# the middle of a run; the files already up to date are skipped (a second call takes
# about a second).
BYTECODE_SKIP='/site-packages/(ray|mypy|mypyc|pip|setuptools|uv|jedi|IPython|pyarrow|mkdocs[^/]*|material|pymdownx|libcst|textual|prompt_toolkit)/'
bytecode_compile() {
  local venv="$1" skip="${2:-$BYTECODE_SKIP}" site
  site="$("$venv/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')"
  "$venv/bin/python" -m compileall -q -j 0 -x "$skip" "$site" >/dev/null \
    || echo "note: some installed modules did not compile" >&2
  "$venv/bin/python" -m compileall -q -j 0 firmware_bridge hil tests >/dev/null
}
