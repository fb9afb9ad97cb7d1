# Sourced by .ci/run and scripts/vm-socketcan: bytecode_compile VENV compiles the bytecode
# of the project (firmware_bridge, hil, tests) and of VENV's installed packages but those
# no process of the VM lane's guest imports (BYTECODE_SKIP, a regular expression on the
# path: Ray, the type checker, the installers, the docs', the study's SciPy, the Rerun SDK
# (the lane's benches run --no-trace), plotting and fonts, mutation testing's libcst, and
# the packages' own test suites). scripts/_venv.sh installs without bytecode: a module's is
# written when it is first imported, and the guest cannot write it (its / is read-only).
# The files already up to date are skipped (a second call takes about a second).
BYTECODE_SKIP='/site-packages/((ray|mypy|mypyc|pip|setuptools|uv|jedi|IPython|pyarrow|mkdocs[^/]*|material|pymdownx|scipy|rerun[^/]*|fontTools|pygments|libcst|matplotlib|textual|prompt_toolkit|PIL|markdown_it|aiohttp)/|([^/]+/)+tests/)'
bytecode_compile() {
  local venv="$1" site
  site="$("$venv/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')"
  "$venv/bin/python" -m compileall -q -j 0 -x "$BYTECODE_SKIP" "$site" >/dev/null \
    || echo "note: some installed modules did not compile" >&2
  "$venv/bin/python" -m compileall -q -j 0 firmware_bridge hil tests >/dev/null
}
