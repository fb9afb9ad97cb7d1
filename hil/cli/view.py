"""``hil view``: open run traces in the Rerun viewer, or render a screenshot headless.

``hil view RUN_DIR|SCENARIO_DIR|FILE.rrd ...`` opens the viewer of the installed
Rerun SDK on every trace found (a run dir: all ``*/trace.rrd``; a scenario dir:
its ``trace.rrd``), one recording per scenario. ``hil view --screenshot OUT.png``
starts the viewer headless (wgpu on Vulkan; a software driver such as Mesa's
lavapipe works), waits until the traces are loaded and the picture is settled,
and saves a PNG of exactly ``--width`` × ``--height`` pixels.
"""

from __future__ import annotations

import argparse
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

from firmware_bridge.errors import ConfigError, QoloError

#: seconds to wait for the headless viewer to come up and load the traces
DEFAULT_TIMEOUT_S = 60.0
#: the picture counts as settled when this many consecutive renders are identical
SETTLED_RENDERS = 2
#: at most this many renders are tried before the last one is taken
MAX_RENDERS = 10


class ViewerError(QoloError):
    """The Rerun viewer cannot be started or cannot render.

    Example scenarios: no Vulkan adapter (install ``mesa-vulkan-drivers``), no
    display for the windowed viewer, the viewer died while loading.
    """


def find_traces(paths: Sequence[str | Path]) -> list[Path]:
    """The ``.rrd`` files named by ``paths`` (files, scenario dirs, run dirs), in order.

    Raises:
        ConfigError: a path does not exist or holds no trace.
    """
    found: list[Path] = []
    for raw in paths:
        p = Path(raw)
        if p.is_file():
            if p.suffix != ".rrd":
                raise ConfigError(str(p), "", "not a Rerun recording (expected a .rrd file)")
            found.append(p)
        elif p.is_dir():
            traces = [p / "trace.rrd"] if (p / "trace.rrd").is_file() else sorted(
                p.glob("*/trace.rrd"))
            if not traces:
                raise ConfigError(str(p), "", "no trace.rrd in this directory or its scenarios")
            found.extend(traces)
        else:
            raise ConfigError(str(p), "", "no such file or directory")
    return found


def rerun_executable() -> Path:
    """The native ``rerun`` binary shipped with the installed SDK.

    Raises:
        ViewerError: it cannot be found.
    """
    try:
        import rerun_cli

        exe = Path(rerun_cli.__file__).parent / "rerun"
        if exe.is_file():
            return exe
    except ImportError:
        pass
    which = shutil.which("rerun")
    if which is None:
        raise ViewerError("the rerun executable was not found (is rerun-sdk installed?)")
    return Path(which)


def open_viewer(traces: Sequence[Path], *, web: bool = False) -> int:
    """Open the viewer on ``traces`` and wait until it is closed; its exit code.

    Raises:
        ViewerError: no display for the native viewer (use ``web`` or a screenshot).
    """
    if not web and sys.platform.startswith("linux") and not (
            os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise ViewerError("no display (DISPLAY/WAYLAND_DISPLAY unset): use --web, "
                          "or --screenshot OUT.png to render headless")
    args = [str(rerun_executable()), *(str(t) for t in traces)]
    if web:
        args.append("--web-viewer")
    return subprocess.call(args)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _reason(path: Path) -> str:
    """The one line of the viewer's log that says why it stopped."""
    lines = [ln.strip() for ln in path.read_text(errors="replace").splitlines()
             if ln.strip() and "XDG_RUNTIME_DIR" not in ln]
    panics = [ln for ln in lines if "panicked" in ln]
    if panics:
        hint = ""
        if "render context" in panics[0] or "adapter" in panics[0]:
            hint = " (no Vulkan adapter: install mesa-vulkan-drivers for software rendering)"
        return panics[0][:300] + hint
    errors = [ln for ln in lines if "error" in ln.lower()]
    return (errors or lines or ["no output"])[-1][:300]


def screenshot(traces: Sequence[Path], out: str | Path, *, width: int = 1600,
               height: int = 1000, timeout_s: float = DEFAULT_TIMEOUT_S) -> Path:
    """Render ``traces`` in a headless viewer and save a PNG of ``width`` × ``height`` px.

    The viewer is started on a free local port and stopped afterwards; the render
    is repeated until :data:`SETTLED_RENDERS` consecutive ones are identical.

    Raises:
        ViewerError: the viewer cannot start, load or render within ``timeout_s`` (s).
    """
    out = Path(out)
    port = _free_port()
    env = dict(os.environ, RUST_LOG=os.environ.get("RUST_LOG", "error"))
    with tempfile.TemporaryDirectory() as tmp:
        log = Path(tmp) / "viewer.log"
        with log.open("w") as log_fh:
            proc = subprocess.Popen(
                [str(rerun_executable()), "--headless", "--bind", "127.0.0.1", "--port",
                 str(port), "--window-size", f"{width}x{height}", "--hide-welcome-screen"],
                stdin=subprocess.DEVNULL, stdout=log_fh, stderr=subprocess.STDOUT, env=env)
        try:
            png = _render(proc, port, traces, time.monotonic() + timeout_s, log)
        finally:
            proc.terminate()
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_bytes(_fit(png, width, height))
    return out


def _render(proc: subprocess.Popen[bytes], port: int, traces: Sequence[Path], deadline: float,
            log: Path) -> bytes:
    """Drive the viewer over its control API (experimental in 0.41): open, wait, render."""
    from rerun.experimental import ViewerClient

    def alive() -> None:
        if proc.poll() is not None:
            raise ViewerError(f"headless viewer exited ({proc.returncode}): {_reason(log)}")
        if time.monotonic() > deadline:
            raise ViewerError("headless viewer timed out")

    while True:
        alive()
        try:
            client = ViewerClient.connect(f"rerun+http://127.0.0.1:{port}/proxy")
            client.get_state()
            break
        except (ConnectionError, OSError, RuntimeError):  # not up yet
            time.sleep(0.1)
    try:
        client.open([str(Path(t).resolve()) for t in traces])
        while client.get_state().loading:
            alive()
            time.sleep(0.1)
        last, same = b"", 0
        for _ in range(MAX_RENDERS):
            alive()
            png = bytes(client.take_screenshot())
            same = same + 1 if png == last else 1
            last = png
            if same >= SETTLED_RENDERS:
                break
    except ViewerError:
        raise
    except Exception as err:  # the experimental client raises plain errors
        alive()
        raise ViewerError(f"headless viewer failed: {err}".splitlines()[0]) from err
    if not last:
        raise ViewerError("headless viewer returned an empty screenshot")
    return last


def _fit(png: bytes, width: int, height: int) -> bytes:
    """The PNG scaled to exactly ``width`` × ``height`` px (a HiDPI render is halved)."""
    import io

    from PIL import Image

    with Image.open(io.BytesIO(png)) as im:
        if im.size == (width, height):
            return png
        buf = io.BytesIO()
        im.resize((width, height), Image.Resampling.LANCZOS).save(buf, format="PNG")
        return buf.getvalue()


def _positive(text: str) -> int:
    value = int(text)
    if value <= 0:
        raise argparse.ArgumentTypeError("must be a positive number of pixels")
    return value


def _do_view(args: argparse.Namespace) -> int:
    traces = find_traces(args.paths)
    if args.screenshot is None:
        return open_viewer(traces, web=args.web)
    out = screenshot(traces, args.screenshot, width=args.width, height=args.height,
                     timeout_s=args.timeout)
    print(f"hil view: wrote {out} ({args.width}x{args.height}) from {len(traces)} trace(s)")
    return 0


def add_subparser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Register ``hil view``."""
    p = subparsers.add_parser(
        "view", help="open run traces in Rerun, or render a screenshot headless",
        description=__doc__.split("\n\n")[1] if __doc__ else None)
    p.add_argument("paths", nargs="+", metavar="RUN_DIR|SCENARIO_DIR|FILE.rrd")
    p.add_argument("--screenshot", metavar="OUT.png", type=Path,
                   help="render headless and save a PNG instead of opening a window")
    p.add_argument("--width", type=_positive, default=1600, help="screenshot width, px")
    p.add_argument("--height", type=_positive, default=1000, help="screenshot height, px")
    p.add_argument("--timeout", type=float, default=DEFAULT_TIMEOUT_S,
                   help="screenshot: seconds to wait for the viewer (default %(default)s)")
    p.add_argument("--web", action="store_true", help="open the web viewer instead")
    p.set_defaults(func=_do_view)
