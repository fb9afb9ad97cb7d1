"""A process-mode vehicle with a short guided calibration (1 s segments), for the bench's
end-to-end calibration tests (a session then takes about 20 s of wall clock)."""

from __future__ import annotations

import shutil
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
PROCESS_VEHICLES = REPO / "scenarios" / "process" / "vehicles"


#: wall-clock delivery bounds wider still than process mode's: the session tests the
#: calibration's flow on a loaded machine, not the stale-sample or link-loss detection
WIDER = {"stale_sample_s": 0.5, "heartbeat_timeout_s": 1.5, "feedback_timeout_s": 1.0}


def short_session_vehicle(folder: Path) -> Path:
    """``folder/qolo_cal.yaml`` (and its nominal profile): qolo_process.yaml with
    Algorithm 1's minimum lengths at 1 s, a 0.5 + 1.5 + 10 x 1.5 s session and the
    :data:`WIDER` delivery bounds."""
    text = (PROCESS_VEHICLES / "qolo_process.yaml").read_text(encoding="utf-8")
    lines = []
    for ln in text.splitlines():
        key = ln.strip().split(":", 1)[0]
        if key in ("min_segment_s", "min_neutral_s"):
            ln = f"  {key}: 1.0"
        elif key in WIDER:
            ln = f"  {key}: {WIDER[key]}"
        lines.append(ln)
    lines += ["calibration_session:", "  settle_s: 0.5", "  neutral_s: 1.5", "  segment_s: 1.5"]
    out = folder / "qolo_cal.yaml"
    out.write_text("\n".join(lines) + "\n", encoding="utf-8")
    shutil.copy(PROCESS_VEHICLES / "qolo_nominal.yaml", folder / "qolo_nominal.yaml")
    return out
