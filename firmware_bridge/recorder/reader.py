"""Reading a flight recording back, including one cut short by a crash.

:func:`open_recording` checks the files of one run (MCAP, this recorder's format,
one session, its files in order from the first) and returns a :class:`Recording`
whose :meth:`~Recording.records` yields every message in the order the controller
produced it (the order written), decoded to :class:`Rec` tuples.

Recovery, as ``mcap recover`` does it: a file without a summary (SIGKILL, power cut)
is read record by record with the library's stream reader; every chunk that was
written whole is used (its CRC checked) and the cut-off tail is ignored, noted in
:attr:`Recording.notes`. A CRC mismatch or an undecodable record *before* the end is
a corrupt file and refused, as is a file with no complete chunk.
"""

from __future__ import annotations

import os
import struct
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any, NamedTuple, cast

from mcap.exceptions import EndOfFile, InvalidMagic, McapError
from mcap.records import Attachment, Channel, Chunk, Footer, Header, Message, Metadata
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap.writer import MCAP0_MAGIC as MAGIC

from firmware_bridge.errors import ConfigError
from firmware_bridge.recorder import schemas as sc
from firmware_bridge.recorder.files import (
    FORMAT,
    METADATA_NAME,
    PROFILE_ATTACHMENT,
    VEHICLE_ATTACHMENT,
    sha256_text,
)

#: the largest record the reader loads (a chunk is at most recorder.chunk_bytes)
RECORD_LIMIT_BYTES = 256 << 20


class Rec(NamedTuple):
    """One decoded message: ``topic``, run time ``t_ns`` (log time minus the origin)
    and the topic's fields (``fields``; see :func:`_decode`)."""

    topic: str
    t_ns: int
    fields: Any


@dataclass
class _File:
    path: Path
    meta: dict[str, str]
    attachments: dict[str, bytes]
    chunks: int = 0
    truncated: bool = False
    complete: bool = False


def _bad(path: Path, what: str, key: str = "") -> ConfigError:
    return ConfigError(str(path), key, what)


def _walk(path: Path, out: _File) -> Iterator[Chunk]:
    """The file's records, metadata and attachments into ``out``; yields each whole chunk
    (recovery: a record cut off by the end of the file ends the walk, noted)."""
    try:
        fh = path.open("rb")
    except FileNotFoundError:
        raise _bad(path, "recording not found") from None
    except IsADirectoryError:
        raise _bad(path, "is a folder, expected an MCAP recording") from None
    except OSError as err:
        raise _bad(path, f"cannot read recording ({err})") from None
    with fh:
        # the reader uses only ``read`` of its stream
        reader = StreamReader(cast("IO[bytes]", _Bounded(fh)), emit_chunks=True, validate_crcs=False,
                              record_size_limit=RECORD_LIMIT_BYTES)
        records = reader.records
        seen = False
        while True:
            try:
                rec = next(records)
            except StopIteration:
                return
            except InvalidMagic:
                if seen:
                    out.truncated = True  # the footer's magic cut off
                    return
                raise _bad(path, "not an MCAP file (no MCAP magic)") from None
            except (EndOfFile, struct.error):
                if _closed_properly(fh):  # a whole file that reads short: a bad record
                    raise _bad(path, "corrupt MCAP file (a record runs past the end of a "
                               "file that was closed properly)") from None
                out.truncated = True
                return
            except (McapError, ValueError, UnicodeDecodeError, OSError, MemoryError) as err:
                raise _bad(path, f"corrupt MCAP file ({type(err).__name__}: {err})") from None
            seen = True
            if isinstance(rec, Header) and rec.profile != "ros2":
                raise _bad(path, f"MCAP profile {rec.profile!r}, expected a qolo flight "
                           "recording (profile ros2)")
            if isinstance(rec, Metadata) and rec.name == METADATA_NAME:
                out.meta = dict(rec.metadata)
            elif isinstance(rec, Attachment):
                out.attachments[rec.name] = bytes(rec.data)
            elif isinstance(rec, Chunk):
                yield rec
            elif isinstance(rec, Footer):
                out.complete = True


class _Bounded:
    """A file read through ``read`` that never asks for more than is left in it: a
    corrupt length field inside a record (a chunk's data length) would otherwise make
    the reader allocate that much before finding the file short."""

    def __init__(self, fh: Any) -> None:
        self._fh = fh
        self._size = os.fstat(fh.fileno()).st_size

    def read(self, n: int = -1) -> bytes:
        if n < 0:
            return bytes(self._fh.read())
        return bytes(self._fh.read(min(n, max(0, self._size - self._fh.tell()))))


def _closed_properly(fh: Any) -> bool:
    """The file ends in the MCAP magic (its writer finished it)."""
    try:
        fh.seek(-len(MAGIC), 2)
        return bool(fh.read(len(MAGIC)) == MAGIC)
    except OSError:
        return False


def _starts_like_mcap(path: Path) -> bool:
    """The file's first bytes are the MCAP magic (or as much of it as the file holds)."""
    try:
        with path.open("rb") as fh:
            head = fh.read(len(MAGIC))
    except OSError:
        return False
    return MAGIC.startswith(head)


def _scan(path: Path) -> _File:
    """Check one file: this format, at least one chunk; count its chunks."""
    out = _File(path, {}, {})
    for _ in _walk(path, out):
        out.chunks += 1
        if out.meta.get("format") != FORMAT:
            break
    if out.meta.get("format") != FORMAT:
        if out.truncated and not out.meta:  # cut off before its metadata, or not MCAP
            if not _starts_like_mcap(path):
                raise _bad(path, "not an MCAP file (no MCAP magic)")
            raise _bad(path, "truncated before its metadata (nothing recorded can be read)")
        raise _bad(path, f"not a qolo flight recording (MCAP metadata {METADATA_NAME}.format "
                   f"{out.meta.get('format')!r}, expected {FORMAT!r})", f"{METADATA_NAME}.format")
    if not out.chunks and not out.complete:
        raise _bad(path, "truncated: no complete chunk (nothing recorded can be read)")
    return out


def _messages(f: _File) -> Iterator[tuple[str, Message]]:
    """(topic, message) of every whole chunk of a file, CRCs checked."""
    channels: dict[int, str] = {}
    for chunk in _walk(f.path, _File(f.path, {}, {})):
        if chunk.uncompressed_size > RECORD_LIMIT_BYTES:  # a corrupt size: never allocated
            raise _bad(f.path, f"corrupt chunk at log time {chunk.message_start_time} ns "
                       f"(uncompressed size {chunk.uncompressed_size} bytes)")
        try:
            inner = breakup_chunk(chunk, validate_crc=True)
        except Exception as err:  # noqa: BLE001 - any undecodable chunk is corruption
            raise _bad(f.path, f"corrupt chunk at log time {chunk.message_start_time} ns "
                       f"({type(err).__name__}: {err})") from None
        for r in inner:
            if isinstance(r, Channel):
                channels[r.id] = r.topic
            elif isinstance(r, Message):
                topic = channels.get(r.channel_id)
                if topic is not None:
                    yield topic, r


@dataclass
class Recording:
    """The files of one recorded run, checked (see the module docstring).

    Attributes:
        paths: the files, first to last.
        meta: the first file's ``qolo`` metadata.
        vehicle_text, profile_text: the vehicle file and profile in force, as read.
        origin_unix_ns: Unix ns of run time 0.
        channels: the ADC channels, in ``/qolo/adc`` order.
        notes: what the reader noticed (a file cut short, where).
    """

    paths: list[Path]
    meta: dict[str, str]
    vehicle_text: str
    profile_text: str
    origin_unix_ns: int
    channels: tuple[str, ...]
    notes: list[str]
    _files: list[_File]

    def records(self, topics: frozenset[str] | None = None) -> Iterator[Rec]:
        """Every message (of ``topics``, default all), in the order written.

        Raises:
            ConfigError: a chunk is corrupt (its CRC, its records).
        """
        origin = self.origin_unix_ns
        for f in self._files:
            for topic, m in _messages(f):
                if topics is not None and topic not in topics:
                    continue
                try:
                    fields = _decode(topic, m.data, origin)
                except (ValueError, struct.error, UnicodeDecodeError) as err:
                    raise _bad(f.path, f"undecodable {topic} message at log time "
                               f"{m.log_time} ns ({err})") from None
                yield Rec(topic, m.log_time - origin, fields)


def _decode(topic: str, data: bytes, origin: int) -> Any:
    if topic == "/qolo/motion":
        return sc.decode_motion(data, origin)
    if topic == "/qolo/adc":
        t, values = sc.decode_adc(data)
        return (t - origin, values)
    if topic in ("/can/rx", "/can/tx"):
        t, *rest = sc.decode_frame(data)
        return (t - origin, *rest)
    if topic == "/qolo/transition":
        return _Strings(data).transition()
    if topic == "/qolo/log":
        return _Strings(data).string()
    return data


class _Strings:
    """A reader of the little CDR layouts the rare topics use (transitions, log lines)."""

    def __init__(self, data: bytes) -> None:
        if data[:4] != sc.CDR_LE:
            raise ValueError("not a little-endian CDR message")
        self.b = data[4:]
        self.i = 0

    def _take(self, fmt: str) -> tuple[Any, ...]:
        size = struct.calcsize("<" + fmt[0])
        self.i += -self.i % size
        out = struct.unpack_from("<" + fmt, self.b, self.i)
        self.i += struct.calcsize("<" + fmt)
        return out

    def string(self) -> str:
        (n,) = self._take("I")
        raw = self.b[self.i:self.i + n - 1]
        self.i += n
        return raw.decode("utf-8")

    def transition(self) -> tuple[str, str, str, str, int, str, str]:
        self._take("iI")
        src, dst, reason, kind = self.string(), self.string(), self.string(), self.string()
        (code,) = self._take("B")
        return src, dst, reason, kind, code, self.string(), self.string()


def open_recording(paths: list[Path] | list[str]) -> Recording:
    """Check and open the files of one recorded run.

    Raises:
        ConfigError: (one line naming the file) missing, not MCAP, not this format,
            corrupt, truncated to nothing, from another session, out of order, or not
            starting at the run's first file; the attachments missing or not matching
            their hashes.
    """
    files = [_scan(Path(p)) for p in paths]
    if not files:
        raise ConfigError("", "", "no recording given")
    first = files[0]
    sid = first.meta.get("session_id", "")
    for k, f in enumerate(files):
        if f.meta.get("session_id") != sid:
            raise _bad(f.path, f"from another run (session {f.meta.get('session_id')}, "
                       f"not {sid} of {first.path.name})", f"{METADATA_NAME}.session_id")
        if f.meta.get("file_index") != str(k):
            hint = ("replay from the run's first file (index 0)" if k == 0
                    else f"expected file {k} of the run")
            raise _bad(f.path, f"is file {f.meta.get('file_index')} of run {sid[:8]}: {hint}",
                       f"{METADATA_NAME}.file_index")
        if f.truncated and k != len(files) - 1:
            raise _bad(f.path, "cut short, yet a later file of the run follows it")
    texts = {}
    for name, key in ((VEHICLE_ATTACHMENT, "vehicle_sha256"), (PROFILE_ATTACHMENT,
                                                                 "profile_sha256")):
        raw = first.attachments.get(name)
        if raw is None:
            raise _bad(first.path, f"no {name} attachment (the vehicle and profile in force)")
        text = raw.decode("utf-8", errors="replace")
        if sha256_text(text) != first.meta.get(key):
            raise _bad(first.path, f"attachment {name} does not match its hash "
                       f"{METADATA_NAME}.{key}", f"{METADATA_NAME}.{key}")
        texts[name] = text
    try:
        origin = int(first.meta["origin_unix_ns"])
        channels = tuple(c for c in first.meta["adc_channels"].split(",") if c)
    except (KeyError, ValueError) as err:
        raise _bad(first.path, f"metadata lacks {err}", METADATA_NAME) from None
    notes = [f"{f.path.name}: cut short (no summary): its {f.chunks} whole chunks are read, "
             "the tail after them is ignored" for f in files if not f.complete]
    return Recording([f.path for f in files], first.meta, texts[VEHICLE_ATTACHMENT],
                     texts[PROFILE_ATTACHMENT], origin, channels, notes, files)


__all__ = ["Rec", "Recording", "open_recording"]
