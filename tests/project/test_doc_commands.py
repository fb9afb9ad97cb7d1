"""The documented commands still work: every ``sh`` block of the README and of
``docs/*.md`` runs, or, where it cannot run here, still names programs, subcommands
and options that exist.

- A fenced block whose info string is ``sh`` (or ``bash``, ``shell``, ``console``) is
  run for real with ``bash -euo pipefail``: one test per page, its blocks in page
  order, in a fresh folder holding links to the repository's ``scenarios/``,
  ``sweeps/``, ``firmware_bridge/``, ``bench/``, ``docs/`` and ``scripts/`` (so ``runs/`` lands
  there, not in the work tree), with this interpreter's ``bin/`` first on ``PATH``.
- ``<!-- commands: check-only (why) -->`` right above a block (the reason is
  required: real SocketCAN, root, a display, a vehicle computer, minutes of
  running) makes it checked only: each command of ours must name a program and a
  subcommand that exist, and every option it uses must be listed by that
  subcommand's ``--help`` (a value given for an option with choices must be one of
  them); a ``scripts/`` file must exist and be executable. Tools that are not ours
  (``ip``, ``candump``, ``systemctl``...) are listed in :data:`EXTERNAL`; any other
  program fails the check, so a new one has to be classified.
- ``<!-- file: NAME -->`` right above a block writes its text to ``NAME`` in the
  page's folder before the page's commands run (a scenario the page then runs).
- Inline code that starts with ``hil``, ``qolo-controller`` or ``python -m`` gets
  the same check as a check-only command, and inline code that is a path under one
  of the repository's folders must exist (placeholders such as ``<name>``, ``…`` or
  ``*`` aside).
- A bare fence (no info string) that holds one of our commands is refused: it
  would escape all of the above.
- The README's links (which MkDocs does not build) must point at files that exist,
  and their anchors at headings that exist, spelt the same by GitHub and MkDocs.
- Code that cites "docs/design.md, <section>" names a heading that design.md has.

Every test here starts processes (the commands, or ``--help``), hence the mark.
"""

from __future__ import annotations

import functools
import importlib.util
import os
import re
import shlex
import subprocess
import sys
import unicodedata
from dataclasses import dataclass
from pathlib import Path

import pytest
from markdown_it import MarkdownIt
from markdown_it.token import Token

#: starts processes (the commands, --help): in the serial pass, among the tests that start
#: no SCHED_FIFO process (the docs' runnable blocks run none), which run last
pytestmark = pytest.mark.wallclock(realtime=False)

REPO = Path(__file__).resolve().parents[2]
PAGES = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]
BIN = Path(sys.executable).parent
SHELL_INFO = {"sh", "bash", "shell", "console"}
#: what a page's folder links to, so relative paths in the docs resolve
LINKED = ("scenarios", "sweeps", "firmware_bridge", "bench", "docs", "scripts")
#: seconds one page's runnable blocks may take, all together
PAGE_TIMEOUT_S = 300
#: programs that are not ours: documented, but their options are theirs to keep
EXTERNAL = frozenset({
    "apt-get", "candump", "canplayer", "cangw", "cansend", "cantools", "cat", "cd", "dtparam",
    "echo", "export", "git", "ip", "journalctl", "kill", "ls", "mkdir", "modprobe", "mypy",
    "odrivetool", "pip", "pip3", "ruff", "sleep", "systemctl", "tc", "wait"})
#: our scripts, and the command line whose --help lists the options they pass on
SCRIPTS: dict[str, tuple[str, ...] | None] = {
    "scripts/suite": ("hil", "run"),
    "scripts/test": ("pytest",),
    "scripts/vm-socketcan": ("pytest",),
    "scripts/mutation": ("python", "scripts/mutation_report.py"),
    "scripts/screenshot": None,  # takes an output path, no options
    "scripts/stress-wallclock": ("pytest",),
}
PYTHONS = frozenset({"python", "python3"})
#: inline code that is a path in the repository, checked to exist
REPO_DIRS = ("firmware_bridge", "hil", "tests", "scripts", "bench", "scenarios", "sweeps",
             "docs")
REPO_PATH = re.compile(rf"({'|'.join(REPO_DIRS)})/[\w./-]*")
PLACEHOLDER = re.compile(r"[<>…*{}]|\.\.\.|\bNAME\b|\bname\b")
MARKER = re.compile(r"^<!--\s*(?P<kind>commands|file):\s*(?P<body>.*?)\s*-->$")
CHECK_ONLY = re.compile(r"^check-only \((?P<why>.+)\)$")
OUR_COMMAND = re.compile(r"^\s*(sudo\s+)?(hil|qolo-controller|pytest|scripts/|python3? -m )")


@dataclass(frozen=True)
class Block:
    """One fenced block of a page: where it starts, its info string, its text, and
    the marker comment right above it (``kind``/``body``, or empty)."""

    page: Path
    line: int  # 1-based line of the opening fence
    info: str
    text: str
    kind: str = ""
    body: str = ""

    @property
    def where(self) -> str:
        return f"{self.page.relative_to(REPO)}:{self.line}"

    @property
    def shell(self) -> bool:
        return self.info.split()[0] in SHELL_INFO if self.info else False

    @property
    def check_only(self) -> bool:
        return self.kind == "commands"


_MD = MarkdownIt("commonmark").enable("table")


@functools.cache
def _tokens(page: Path) -> list[Token]:
    return _MD.parse(page.read_text(encoding="utf-8"))


@functools.cache
def blocks(page: Path) -> tuple[Block, ...]:
    """The page's fenced blocks with their markers.

    Raises:
        ValueError: a marker that is malformed, or not right above a fence.
    """
    lines = page.read_text(encoding="utf-8").splitlines()
    fence_starts = {}
    for tok in _tokens(page):
        if tok.type == "fence" and tok.map is not None:
            fence_starts[tok.map[0]] = tok
    out = []
    for i, text in enumerate(lines):
        m = MARKER.match(text.strip())
        if m is None:
            continue
        if i + 1 not in fence_starts:
            raise ValueError(f"{page.name}:{i + 1}: a {m['kind']} marker must stand right above a fence")
        if m["kind"] == "commands" and not CHECK_ONLY.match(m["body"]):
            raise ValueError(f"{page.name}:{i + 1}: expected <!-- commands: check-only (why) -->")
    for start, tok in sorted(fence_starts.items()):
        above = MARKER.match(lines[start - 1].strip()) if start > 0 else None
        out.append(Block(page, start + 1, tok.info.strip(), tok.content,
                         above["kind"] if above else "", above["body"] if above else ""))
    return tuple(out)


def _parsed(page: Path) -> tuple[Block, ...]:
    """The page's blocks, or none if a marker is malformed (collection goes on; the
    marker test names the problem)."""
    try:
        return blocks(page)
    except ValueError:
        return ()


def _all_blocks() -> list[Block]:
    return [b for page in PAGES for b in _parsed(page)]


# -- one command line into simple commands --------------------------------------------------
def _logical_lines(text: str) -> list[str]:
    """Lines with backslash continuations joined; markdown's escaped pipes and the pipes
    of a synopsis (``all|none``, no spaces) are alternatives, not shell pipes."""
    joined = re.sub(r"\\\n", " ", text).replace("\\|", "/")
    return [re.sub(r"(?<=\S)\|(?=\S)", "/", ln) for ln in joined.splitlines() if ln.strip()]


def simple_commands(line: str) -> list[list[str]]:
    """The simple commands of one shell line, as word lists: split at ``&&``, ``||``,
    ``|``, ``;`` and ``&``; redirections and their targets dropped; comments dropped."""
    lex = shlex.shlex(line, posix=True, punctuation_chars=True)
    lex.whitespace_split = True
    lex.commenters = "#"
    try:
        words = list(lex)
    except ValueError:  # an unbalanced quote in prose-like code: plain words
        words = line.split("#")[0].split()
    cmds: list[list[str]] = [[]]
    skip = False
    for w in words:
        if skip:
            skip = False
            continue
        if w in {"&&", "||", "|", ";", "&", ";;"}:
            cmds.append([])
        elif w in {"<", ">", ">>", "2>", "&>", "2>&1"} or w.startswith(">"):
            skip = w in {"<", ">", ">>", "2>", "&>"}
        else:
            cmds[-1].append(w)
    return [c for c in cmds if c]


def _strip_prefix(words: list[str]) -> list[str]:
    """Drop ``VAR=value`` assignments, ``sudo``, ``exec``, ``time`` in front."""
    i = 0
    while i < len(words) and (re.match(r"^[A-Z_][A-Z0-9_]*=", words[i])
                              or words[i] in {"sudo", "exec", "time", "env", "nohup"}):
        i += 1
    return words[i:]


def _options(words: list[str]) -> list[tuple[str, str | None]]:
    """(option, the word after it or None) for every option word: synopsis brackets
    stripped, ``--opt=value`` split, nothing after a bare ``--``."""
    clean = [w.strip("[]") for w in words]
    out = []
    for i, w in enumerate(clean):
        if w == "--":
            break
        if w.startswith("-") and len(w) > 1 and not re.match(r"^-\d", w):
            opt, eq, val = w.partition("=")
            nxt = val if eq else (clean[i + 1] if i + 1 < len(clean) else None)
            out.append((opt, nxt))
    return out


# -- --help of our programs -------------------------------------------------------------------
def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PATH"] = f"{BIN}{os.pathsep}{env.get('PATH', '')}"
    env["PYTHONDONTWRITEBYTECODE"] = "1"
    return env


@functools.cache
def help_text(*argv: str) -> str:
    """``argv --help`` run from the repository root (cached); fails the test if it
    does not exit 0."""
    cmd = list(argv)
    if cmd[0] in PYTHONS:
        cmd[0] = sys.executable
    elif cmd[0] == "pytest":
        cmd = [sys.executable, "-m", "pytest", "-p", "no:cacheprovider"]
    elif (BIN / cmd[0]).exists():
        cmd[0] = str(BIN / cmd[0])
    cp = subprocess.run([*cmd, "--help"], cwd=REPO, env=_env(), capture_output=True,
                        text=True, timeout=120, check=False)
    assert cp.returncode == 0, f"{' '.join(argv)} --help: exit {cp.returncode}\n{cp.stderr[-2000:]}"
    return cp.stdout


def _listed(help_: str) -> tuple[set[str], dict[str, set[str]]]:
    opts = set(re.findall(r"(?<![\w-])(--?[A-Za-z][\w-]*)", help_))
    choices = {m[0]: set(m[1].split(",")) for m in re.findall(r"(--?[\w-]+)[ =]\{([^}]+)\}", help_)}
    return opts, choices


def _check_options(label: str, words: list[str], help_: str) -> list[str]:
    known, choices = _listed(help_)
    problems = []
    for opt, val in _options(words):
        if opt not in known:
            problems.append(f"{label}: option {opt} is not in its --help")
        elif opt in choices and val is not None and not val.startswith("-") and \
                re.fullmatch(r"[a-z0-9_.-]+", val) and val not in choices[opt]:
            problems.append(f"{label}: {opt} {val}: expected one of {sorted(choices[opt])}")
    return problems


@functools.cache
def _hil_subcommands() -> frozenset[str]:
    from hil.cli.main import SUBCOMMANDS
    return frozenset(s.replace("_", "-") for s in SUBCOMMANDS)


def _module_exists(name: str) -> bool:
    if str(REPO) not in sys.path:
        sys.path.insert(0, str(REPO))
    try:
        return importlib.util.find_spec(name) is not None
    except ModuleNotFoundError:
        return False


def check_command(words: list[str]) -> list[str]:
    """What is wrong with one simple command (empty when nothing is): the checks of a
    check-only block."""
    words = _strip_prefix(words)
    if not words:
        return []
    prog, args = words[0], words[1:]
    label = " ".join(words[:3])
    name = Path(prog).name
    if prog.startswith("scripts/"):
        path = REPO / prog
        if prog not in SCRIPTS or not path.is_file() or not os.access(path, os.X_OK):
            return [f"{prog}: no such script (or not listed in SCRIPTS)"]
        via = SCRIPTS[prog]
        if via is None:
            return [f"{label}: takes no options"] if _options(args) else []
        return _check_options(label, args, help_text(*via))
    if name == "hil":
        sub = next((a for a in args if not a.startswith("-")), None)
        if sub is None:
            return _check_options(label, args, help_text("hil"))
        if sub not in _hil_subcommands():
            return [f"hil {sub}: no such subcommand (hil --help lists {sorted(_hil_subcommands())})"]
        return _check_options(label, args[args.index(sub) + 1:], help_text("hil", sub))
    if name in {"qolo-controller", "rerun", "mkdocs"}:
        if name == "mkdocs" and not (BIN / "mkdocs").exists():
            return []  # the docs extra is not installed here; .ci/run builds the site
        verb = [a for a in args[:1] if not a.startswith("-") and (
            name == "mkdocs" or (name, a) == ("qolo-controller", "calibrate"))]
        return _check_options(label, args[len(verb):], help_text(name, *verb))
    if name == "pytest":
        return _check_options(label, args, help_text("pytest"))
    if name in PYTHONS or re.fullmatch(r"python3?(\.\d+)?", name):
        if len(args) >= 2 and args[0] == "-m":
            mod, rest = args[1], args[2:]
            if mod == "pytest":
                return _check_options(label, rest, help_text("pytest"))
            if not _module_exists(mod):
                return [f"python -m {mod}: no such module"]
            return _check_options(label, rest, help_text("python", "-m", mod)) if _options(rest) else []
        return [] if not args or args[0] == "-c" else [f"{label}: run modules with -m"]
    if name in EXTERNAL:
        return []
    return [(f"{prog}: a program these tests do not know (ours: add a check; "
             "someone else's: add it to EXTERNAL)")]


# -- the tests --------------------------------------------------------------------------------
def test_markers_are_well_formed_and_bare_fences_hold_no_command() -> None:
    problems = []
    for page in PAGES:
        try:
            found = blocks(page)
        except ValueError as err:
            problems.append(str(err))
            continue
        for b in found:
            if not b.info and any(OUR_COMMAND.match(ln) for ln in b.text.splitlines()):
                problems.append(f"{b.where}: commands in a bare fence: fence them as ```sh")
            if b.kind == "commands" and not b.shell:
                problems.append(f"{b.where}: a commands marker above a {b.info or 'bare'} fence")
            if b.kind == "file" and (b.shell or not re.fullmatch(r"[\w.-]+", b.body)):
                problems.append(f"{b.where}: <!-- file: NAME --> needs a plain file name and a data block")
    assert not problems, "\n".join(problems)
    assert sum(b.shell for b in _all_blocks()) >= 20  # the collector sees the blocks


def _runnable_pages() -> list[Path]:
    return [p for p in PAGES if any(b.shell and not b.check_only for b in _parsed(p))]


def _page_dir(tmp: Path) -> Path:
    for name in LINKED:
        (tmp / name).symlink_to(REPO / name, target_is_directory=True)
    return tmp


@pytest.mark.parametrize("page", _runnable_pages(), ids=lambda p: p.name)
def test_runnable_blocks_run(page: Path, tmp_path: Path) -> None:
    """Every block of the page that is not check-only runs, in page order, and exits 0."""
    work = _page_dir(tmp_path)
    for b in blocks(page):
        if b.kind == "file":
            (work / b.body).write_text(b.text, encoding="utf-8")
        if not b.shell or b.check_only:
            continue
        cp = subprocess.run(["bash", "-euo", "pipefail", "-c", b.text], cwd=work, env=_env(),
                            capture_output=True, text=True, timeout=PAGE_TIMEOUT_S, check=False)
        assert cp.returncode == 0, (
            f"{b.where}: exit {cp.returncode}\n{b.text}\n--- stdout\n{cp.stdout[-3000:]}"
            f"\n--- stderr\n{cp.stderr[-3000:]}")


def _check_only_blocks() -> list[Block]:
    return [b for b in _all_blocks() if b.shell and b.check_only]


@pytest.mark.parametrize("block", _check_only_blocks(), ids=lambda b: b.where)
def test_check_only_blocks_name_real_programs_and_options(block: Block) -> None:
    problems = [p for line in _logical_lines(block.text) for words in simple_commands(line)
                for p in check_command(words)]
    assert not problems, f"{block.where}:\n" + "\n".join(problems)


def _inline_code(page: Path) -> list[str]:
    out = []
    for tok in _tokens(page):
        for child in tok.children or []:
            if child.type == "code_inline":
                out.append(child.content)
    return out


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.name)
def test_inline_commands_and_paths_exist(page: Path) -> None:
    problems = []
    for code in _inline_code(page):
        text = code.strip()
        if re.match(r"^(hil|qolo-controller)(\s+[\w-]+)?:", text):
            continue  # a message the program prints (``hil run: error: ...``), not a command
        if re.match(r"^(hil|qolo-controller)(\s|$)|^python3? -m \S", text):
            for line in _logical_lines(text):
                for words in simple_commands(line):
                    problems += check_command(words)
        elif (REPO_PATH.fullmatch(text) and not PLACEHOLDER.search(text)
              and not (REPO / text).exists()):
            problems.append(f"{text}: no such path in the repository")
    assert not problems, f"{page.relative_to(REPO)}:\n" + "\n".join(sorted(set(problems)))


# -- the README's links -----------------------------------------------------------------------
def mkdocs_slug(title: str) -> str:
    """MkDocs' heading ids (Python-Markdown's toc ``slugify``)."""
    s = unicodedata.normalize("NFKD", title).encode("ascii", "ignore").decode("ascii")
    s = re.sub(r"[^\w\s-]", "", s).strip().lower()
    return re.sub(r"[-\s]+", "-", s)


def github_slug(title: str) -> str:
    """GitHub's heading anchors: lower case, punctuation dropped, each space a hyphen."""
    return re.sub(r"[^\w\- ]", "", title.lower()).replace(" ", "-")


def _headings(page: Path) -> list[str]:
    toks = _tokens(page)
    return [toks[i + 1].content.replace("`", "") for i, t in enumerate(toks)
            if t.type == "heading_open"]


def test_readme_links_resolve() -> None:
    readme = REPO / "README.md"
    problems, links = [], 0
    for tok in _tokens(readme):
        for child in tok.children or []:
            target = child.attrs.get("href") or child.attrs.get("src") if child.attrs else None
            if not isinstance(target, str) or re.match(r"^[a-z]+:", target):
                continue
            links += 1
            path, _, anchor = target.partition("#")
            dest = (readme.parent / path) if path else readme
            if not dest.exists():
                problems.append(f"{target}: no such file")
            elif anchor:
                titles = _headings(dest)
                if anchor not in {mkdocs_slug(t) for t in titles}:
                    problems.append(f"{target}: no heading with that anchor in {path or 'README.md'}")
                elif anchor not in {github_slug(t) for t in titles}:
                    problems.append(f"{target}: GitHub spells that heading's anchor differently")
    assert links >= 10, "the README's links were not found"
    assert not problems, "\n".join(problems)


# -- citations of the design document ---------------------------------------------------------
CITATION = re.compile(r"docs/design\.md, (?:\*)?([^)<\n\"][^)\n\"]*)")


def test_code_cites_sections_that_exist() -> None:
    """Docstrings and comments cite "docs/design.md, <section>": each must start with the
    title of one of its headings (so "the safety chain stage 5" names "The safety chain")."""
    titles = [t.lower() for t in _headings(REPO / "docs" / "design.md")]
    problems, cited = [], 0
    for folder in ("firmware_bridge", "hil", "tests", "bench", "scripts"):
        for path in sorted((REPO / folder).rglob("*.py")):
            for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
                for m in CITATION.finditer(line):
                    cited += 1
                    text = m[1].strip().lower()
                    if not any(text.startswith(t) for t in titles):
                        problems.append(f"{path.relative_to(REPO)}:{n}: {m[0]}")
    assert cited >= 20, "no citations found"
    assert not problems, "cited sections that docs/design.md does not have:\n" + "\n".join(problems)


# -- the examples in --help texts -------------------------------------------------------------
#: an example command line in a --help text: indented, starts with one of our programs
HELP_EXAMPLE = re.compile(r"^\s+(\$ )?(hil|qolo-controller) [^:]")
#: a word of an example that is a path in the repository (relative to the repository root)
HELP_PATH = re.compile(rf"^({'|'.join(REPO_DIRS)})/[\w./-]+\.(yaml|csv|mcap|blf|asc|json|toml)$")


def _help_programs() -> list[tuple[str, ...]]:
    return [("hil",), *[("hil", s) for s in sorted(_hil_subcommands())],
            ("qolo-controller",), ("qolo-controller", "calibrate")]


def help_examples(help_: str) -> list[str]:
    """The example command lines of a --help text (continuations joined), its usage
    lines aside."""
    lines, out, cont = help_.splitlines(), [], ""
    for line in lines:
        if cont:
            cont += " " + line.strip()
        elif (HELP_EXAMPLE.match(line) and not line.lstrip().startswith("usage:")
              and (" -" in line or "/" in line)):  # prose naming a program has neither
            cont = line.strip().removeprefix("$ ")
        else:
            continue
        if cont.endswith("\\"):
            cont = cont[:-1].rstrip()
            continue
        out.append(cont)
        cont = ""
    return out


def test_help_examples_parse_continuations() -> None:
    text = ("usage: hil x\n\nexamples:\n  hil run runs/a.yaml \\\n      --out b\n"
            "  qolo-controller as its own process\n")
    assert help_examples(text) == ["hil run runs/a.yaml --out b"]


@pytest.mark.parametrize("argv", _help_programs(), ids=" ".join)
def test_help_examples_name_real_options_and_paths(argv: tuple[str, ...]) -> None:
    """Every example in a program's --help names options that exist, and every path in
    it (a file under one of the repository's folders) resolves."""
    problems = []
    for example in help_examples(help_text(*argv)):
        for words in simple_commands(example):
            problems += check_command(words)
            problems += [f"{example}: {w}: no such file in the repository" for w in words
                         if HELP_PATH.match(w) and not PLACEHOLDER.search(w)
                         and not (REPO / w).exists()]
    assert not problems, f"{' '.join(argv)} --help:\n" + "\n".join(problems)


def test_help_examples_are_found() -> None:
    """The collector sees the examples (the bench's first session among them)."""
    found = [e for argv in _help_programs() for e in help_examples(help_text(*argv))]
    assert any(e.startswith("hil bench scenarios/bench/forward.yaml") for e in found), found
    assert len(found) >= 5
