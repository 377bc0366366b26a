"""A sweep's journal: every finished task's results, appended to one file.

A sweep keeps its finished tasks in ``OUT.parts/journal.dvfj``, one record per
task, appended by the one process that holds the output's lock as results
arrive from the workers. However many tasks a sweep has, this is one file.

A record is a 32-byte prefix, a JSON header and a payload::

    b"dvfpart\\x01" | header bytes (u64) | payload bytes (u64) | CRC-32 (u32) | 4 zero bytes
    header (JSON, UTF-8, padded with spaces to a multiple of 8 bytes)
    payload (the arrays' bytes, each padded to a multiple of 8 bytes)

little-endian, the CRC-32 over header and payload. The header names the task
(``task``: grid point, first member, member count), whether it finished
(``status``: ``"done"``, or ``"failed"`` with its ``error``), the SHA-256 of the
sweep file and of the code that ran it, and each array's name, dtype, shape
and offset in the payload.

A record counts only if its CRC-32 matches and it is a task of the sweep being
run, by the same code, with the member indices its task expects
(:meth:`Journal.scan`). A record that does not is skipped, and the scan goes on
at the next record prefix, so one corrupted record costs one task, which is
run again. A write that a kill cut short leaves a torn record at the end; the
next writer rewrites the file to hold its good records alone before it appends.
The file is flushed after every record (a killed process loses none of them)
and synced to disk at most once a second and at the end.
"""

import json
import mmap
import os
import struct
import time
import zlib
from pathlib import Path

import numpy as np

MAGIC = b"dvfpart\x01"
PREFIX = struct.Struct("<8sQQI4x")
NAME = "journal.dvfj"
#: seconds between two syncs of the journal to disk while records arrive
SYNC_EVERY = 1.0


def _pad(n):
    return -n % 8


class Record:
    """One good record: its task, status and header, and where in the file it starts,
    its payload starts and it ends."""

    __slots__ = ("task", "status", "header", "start", "payload_at", "end")

    def __init__(self, header, start, payload_at, end):
        self.task = tuple(header["task"])
        self.status = header["status"]
        self.header = header
        self.start, self.payload_at, self.end = start, payload_at, end


def encode(header, arrays=None):
    """The bytes of one record: ``header`` (a dict) and ``arrays`` (name -> array)."""
    header = dict(header)
    blobs, specs, at = [], [], 0
    for name, value in (arrays or {}).items():
        a = np.ascontiguousarray(value)
        if a.dtype.kind not in "fiub":
            raise TypeError(f"{name}: only numeric arrays go into a journal, not {a.dtype}")
        raw = a.tobytes()
        specs.append([name, a.dtype.str, list(a.shape), at])
        blobs += [raw, b"\0" * _pad(len(raw))]
        at += len(raw) + _pad(len(raw))
    header["arrays"] = specs
    text = json.dumps(header, separators=(",", ":")).encode()
    text += b" " * _pad(len(text))
    payload = b"".join(blobs)
    crc = zlib.crc32(payload, zlib.crc32(text))
    return PREFIX.pack(MAGIC, len(text), len(payload), crc) + text + payload


class Journal:
    """The journal at ``path``: scan it, read its records' arrays, append to it."""

    def __init__(self, path):
        self.path = Path(path)
        self._file = None
        self._synced = 0.0

    # -- reading --------------------------------------------------------------------------

    def scan(self, accept=None, repair=False):
        """The good records in file order, and the number of bad stretches between them.

        ``accept(header, members)`` (``members``: the record's member indices, or None
        for a failure) says whether a record that reads back intact belongs; one that
        does not counts as bad. With ``repair`` (the writer, holding the lock), a file
        with anything but good records (a torn write at its end, corrupted or foreign
        records) is rewritten to hold its good records alone, so that appends follow
        good data and a later scan finds nothing bad.
        """
        records, bad = [], 0
        size = self.path.stat().st_size if self.path.is_file() else 0
        if size:
            with open(self.path, "rb") as fh, mmap.mmap(fh.fileno(), 0,
                                                         access=mmap.ACCESS_READ) as mm:
                at = 0
                while at < size:
                    rec, nxt = self._record_at(mm, at, size, accept)
                    if rec is not None:
                        records.append(rec)
                        at = nxt
                        continue
                    bad += 1
                    found = mm.find(MAGIC, at + 1)
                    if found < 0:
                        break
                    at = found
        clean = sum(r.end - r.start for r in records) == size
        if repair and not clean:
            self._rewrite(records)
            return self.scan(accept)[0], bad
        return records, bad

    def _rewrite(self, records):
        """Replace the file by one of ``records`` alone (a temporary file, then rename)."""
        tmp = self.path.with_name(self.path.name + ".tmp")
        with open(self.path, "rb") as src, open(tmp, "wb") as dst:
            for rec in records:
                src.seek(rec.start)
                dst.write(src.read(rec.end - rec.start))
            dst.flush()
            os.fsync(dst.fileno())
        os.replace(tmp, self.path)

    @staticmethod
    def _record_at(mm, at, size, accept):
        """The record starting at ``at`` and the offset after it, or (None, None)."""
        if at + PREFIX.size > size:
            return None, None
        magic, hlen, plen, crc = PREFIX.unpack_from(mm, at)
        start = at + PREFIX.size
        if magic != MAGIC or hlen % 8 or plen % 8 or start + hlen + plen > size:
            return None, None
        head = mm[start:start + hlen]
        if zlib.crc32(memoryview(mm)[start + hlen:start + hlen + plen], zlib.crc32(head)) != crc:
            return None, None
        try:
            header = json.loads(head)
            rec = Record(header, at, start + hlen, start + hlen + plen)
            members = None
            if rec.status == "done":
                members = _array(mm, rec, "member")
        except (ValueError, KeyError, TypeError):
            return None, None
        if rec.status not in ("done", "failed") or (accept is not None
                                                    and not accept(header, members)):
            return None, None
        return rec, start + hlen + plen

    def read(self, record, exclude=()):
        """The arrays of ``record`` (name -> array, copied out of the file), but those
        named in ``exclude``."""
        return self.read_all([record], exclude)[0]

    def read_all(self, records, exclude=()):
        """:meth:`read` of each of ``records``, in order, through one map of the file."""
        if not records:
            return []
        with open(self.path, "rb") as fh, mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ) as mm:
            return [{spec[0]: _array(mm, rec, spec[0]).copy()
                     for spec in rec.header["arrays"] if spec[0] not in exclude}
                    for rec in records]

    def mapped(self):
        """The whole file as a read-only memory map of bytes (for :meth:`view`)."""
        return np.memmap(self.path, dtype=np.uint8, mode="r")

    @staticmethod
    def view(record, name, whole):
        """Array ``name`` of ``record`` as a view of ``whole`` (:meth:`mapped`): read from
        the file only when used (velocity histories, too large to copy)."""
        for key, dtype, shape, at in record.header["arrays"]:
            if key == name:
                dt = np.dtype(dtype)
                start = record.payload_at + at
                size = dt.itemsize * int(np.prod(shape, dtype=np.int64))
                return whole[start:start + size].view(dt).reshape(shape)
        raise KeyError(name)

    # -- writing --------------------------------------------------------------------------

    def open(self):
        """Open for appending (the caller holds the output's lock)."""
        self._file = open(self.path, "ab")
        return self

    def append(self, header, arrays=None):
        """Append one record; returns its :class:`Record`."""
        data = encode(header, arrays)
        at = self._file.tell()
        self._file.write(data)
        self._file.flush()  # in the OS: a kill of this process loses nothing written
        now = time.monotonic()
        if now - self._synced > SYNC_EVERY:
            os.fsync(self._file.fileno())
            self._synced = now
        hlen = PREFIX.unpack_from(data, 0)[1]
        return Record(json.loads(data[PREFIX.size:PREFIX.size + hlen]), at,
                      at + PREFIX.size + hlen, at + len(data))

    def close(self):
        if self._file is not None:
            self._file.flush()
            os.fsync(self._file.fileno())
            self._file.close()
            self._file = None

    def __enter__(self):
        return self.open()

    def __exit__(self, *exc):
        self.close()


def _array(mm, record, name):
    for key, dtype, shape, at in record.header["arrays"]:
        if key == name:
            dt = np.dtype(dtype)
            count = int(np.prod(shape, dtype=np.int64))
            return np.frombuffer(mm, dtype=dt, count=count,
                                 offset=record.payload_at + at).reshape(shape)
    raise KeyError(name)
