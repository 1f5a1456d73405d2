"""The recording reader's fast path: messages found through the chunks' message indexes, sample blocks decoded
with numpy straight from the protobuf bytes (no per-message objects), side channels with cached protobuf classes.

Used by domain.recording.reader for the extraction read (no wire bytes, no validation, no recovery). Anything this
path does not know (another compression, a field it cannot place, counts that differ from the summary) raises
NoFastPath and the reader falls back to the mcap library, so the result is always the library's. A SampleBlock is a
sequence of varints only (scalars, and packed repeated sint32 / uint32 fields: tag, length, values), so the whole
concatenated stream of blocks is decoded in one vectorised pass and then split by field, all messages at once.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import zstandard
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

OP_CHUNK, OP_MESSAGE_INDEX, OP_MESSAGE = 0x06, 0x07, 0x05
_CHUNK_HEAD = struct.Struct("<QQQI")  #: message start/end time, uncompressed size, uncompressed CRC
_F = descriptor_pb2.FieldDescriptorProto
#: protobuf types this decoder turns into numpy (all varint-encoded)
_VARINT_TYPES = {_F.TYPE_UINT32, _F.TYPE_UINT64, _F.TYPE_SINT32, _F.TYPE_SINT64, _F.TYPE_INT32, _F.TYPE_INT64,
                 _F.TYPE_BOOL}
_ZSTD = zstandard.ZstdDecompressor()
_CLASSES: dict[tuple[str, bytes], Any] = {}  #: (schema name, schema data) -> protobuf class, over every file read


class NoFastPath(Exception):
    """This file needs the mcap library's reader (the fast path does not handle something in it)."""


class ChunkCRCError(Exception):
    """A chunk's decompressed records fail its CRC."""


def message_class(schema: Any) -> Any:
    """The protobuf class of an MCAP protobuf schema, built once per distinct schema (not once per file)."""
    key = (schema.name, bytes(schema.data))
    cls = _CLASSES.get(key)
    if cls is None:
        fds = descriptor_pb2.FileDescriptorSet.FromString(key[1])
        pool = descriptor_pool.DescriptorPool()
        pending = {fd.name: fd for fd in fds.file}

        def add(fd: descriptor_pb2.FileDescriptorProto) -> None:
            for dep in fd.dependency:
                if dep in pending:
                    add(pending.pop(dep))
            pool.Add(fd)

        while pending:
            add(pending.popitem()[1])
        cls = _CLASSES[key] = message_factory.GetMessageClass(pool.FindMessageTypeByName(schema.name))
    return cls


def _fields(schema: Any) -> dict[int, tuple[str, int, bool]]:
    """field number -> (name, protobuf type, repeated) of a schema's message; NoFastPath for non-varint fields."""
    desc = message_class(schema).DESCRIPTOR
    out = {}
    for f in desc.fields:
        if f.type not in _VARINT_TYPES:
            raise NoFastPath(f"field {f.name} is not a varint")
        out[f.number] = (f.name, f.type, bool(f.is_repeated))
    return out


def _chunk_records(data: memoryview, ci: Any) -> np.ndarray:
    """The decompressed records of one chunk (CRC-checked where the writer computed one) as uint8."""
    pos = ci.chunk_start_offset
    if data[pos] != OP_CHUNK:
        raise NoFastPath("chunk index does not point at a chunk")
    _, _, usize, ucrc = _CHUNK_HEAD.unpack_from(data, pos + 9)
    pos += 9 + _CHUNK_HEAD.size
    (clen,) = struct.unpack_from("<I", data, pos)
    compression = bytes(data[pos + 4:pos + 4 + clen]).decode()
    pos += 4 + clen
    (rlen,) = struct.unpack_from("<Q", data, pos)
    raw = data[pos + 8:pos + 8 + rlen]
    if compression == "zstd":
        out = _ZSTD.decompress(raw, max_output_size=usize)
    elif compression == "":
        out = bytes(raw)
    else:
        raise NoFastPath(f"compression {compression!r}")
    if len(out) != usize:
        raise NoFastPath("chunk size differs from its header")
    if ucrc and zlib.crc32(out) != ucrc:
        raise ChunkCRCError("chunk CRC mismatch")
    return np.frombuffer(out, np.uint8)


def _u64_at(buf: np.ndarray, pos: np.ndarray) -> np.ndarray:
    """Little-endian uint64 at each byte position of buf."""
    return np.ascontiguousarray(buf[pos[:, None] + np.arange(8)]).view("<u8").ravel()


def indexed(data: memoryview, summary: Any, channel_ids: set[int]) -> dict[int, tuple[np.ndarray, np.ndarray,
                                                                                         np.ndarray]]:
    """channel id -> (message data bytes concatenated (uint8), each message's start in it, its length), in file
    order, for the channels asked; found through each chunk's message index. The chunks holding them are
    decompressed (and CRC-checked) once each and their records laid end to end, so every message of every channel is
    located and checked in one vectorised pass. NoFastPath when a channel's message count differs from the summary's
    statistics or an index does not point at a message of its channel inside its chunk."""
    records, offsets, channels, limits = [], [], [], []
    base = 0
    for ci in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
        found = []
        for cid in channel_ids:
            at = ci.message_index_offsets.get(cid)
            if at is None:
                continue
            if data[at] != OP_MESSAGE_INDEX:
                raise NoFastPath("message index offset does not point at a message index")
            (n_bytes,) = struct.unpack_from("<I", data, at + 1 + 8 + 2)
            if n_bytes:
                found.append((cid, np.frombuffer(data, "<u8", n_bytes // 8, at + 1 + 8 + 2 + 4)[1::2]))
        if not found:
            continue
        chunk = _chunk_records(data, ci)
        for cid, offs in found:
            if len(offs) and int(offs.max()) > len(chunk):  # (and no wrap-around below: offsets are unsigned)
                raise NoFastPath("message index offset out of its chunk")
            offsets.append(offs.astype(np.int64) + base)
            channels.append(np.full(len(offs), cid, np.int64))
            limits.append(np.full(len(offs), base + len(chunk), np.int64))
        records.append(chunk)
        base += len(chunk)
    counts = summary.statistics.channel_message_counts if summary.statistics is not None else None
    if counts is None:
        raise NoFastPath("no statistics in the summary")
    if not records:
        if any(counts.get(cid, 0) for cid in channel_ids):
            raise NoFastPath("message index counts differ from the summary")
        return {cid: (np.zeros(0, np.uint8), np.zeros(0, np.int64), np.zeros(0, np.int64)) for cid in channel_ids}
    recs = np.concatenate(records) if len(records) > 1 else records[0]
    off, chan, limit = np.concatenate(offsets), np.concatenate(channels), np.concatenate(limits)
    if np.any(off + 31 > limit) or np.any(recs[np.minimum(off, len(recs) - 1)] != OP_MESSAGE):
        raise NoFastPath("message index offset does not point at a message")
    length = _u64_at(recs, off + 1).astype(np.int64) - 22  # channel, sequence, log and publish time
    if np.any(length < 0) or np.any(off + 31 + length > limit) or np.any(
            (recs[off + 9].astype(np.int64) | (recs[off + 10].astype(np.int64) << 8)) != chan):
        raise NoFastPath("message record out of its chunk or of another channel")
    order = np.lexsort((off, chan))  # by channel, each in file order
    chan, first = chan[order], (off + 31)[order]
    length = length[order]
    mv = memoryview(recs)
    out = {}
    for cid in channel_ids:
        lo, hi = np.searchsorted(chan, [cid, cid + 1])
        if counts.get(cid, 0) != hi - lo:
            raise NoFastPath("message index counts differ from the summary")
        n = length[lo:hi]
        joined = b"".join([mv[o:o + k] for o, k in zip(first[lo:hi].tolist(), n.tolist(), strict=True)])
        out[cid] = (np.frombuffer(joined, np.uint8), np.cumsum(n) - n, n)
    return out


@dataclass
class _Layout:
    """Where one message's fields sit, in varints from its first: tags (position, value), scalars (name ->
    position of the value), packed fields (name -> (first value, end, position of the length))."""

    tags: list[tuple[int, int]]
    scalars: dict[str, int]
    packed: dict[str, tuple[int, int, int]]


@dataclass
class Varints:
    """Every varint of a byte stream: `vals` each one's value as uint32, exact for varints of up to 3 bytes (every
    sample value, tag and length); `ends` the byte index of each one's last byte; `long` the indexes of the longer
    ones (device times, sample indexes) and `long_vals` their exact values (uint64)."""

    vals: np.ndarray
    ends: np.ndarray
    long: np.ndarray
    long_vals: np.ndarray

    def value(self, i: int) -> int:
        """The exact value of varint i."""
        j = int(np.searchsorted(self.long, i))
        return int(self.long_vals[j]) if j < len(self.long) and int(self.long[j]) == i else int(self.vals[i])


def split_varints(buf: np.ndarray) -> Varints:
    """Split a byte stream (uint8) into its varints, vectorised: a varint ends at each byte below 0x80; the last
    four bytes up to each end are read as one little-endian uint32 (one gather from an unaligned view), whose
    continuation bits say how many of them belong to it (1-3: a shift; 4 or more: the few `long` ones, read byte
    by byte). NoFastPath when the stream does not end on a complete varint."""
    n = len(buf)
    if not n or buf[-1] >= 0x80:
        raise NoFastPath("stream does not end with a complete varint")
    padded = np.zeros(n + 3, np.uint8)  # three zero bytes first: no continuation bits before the stream
    padded[3:] = buf
    ends = np.flatnonzero(buf < 0x80)
    # window i = bytes i-3 .. i of buf, byte i the most significant (a uint32 view at every byte offset)
    win = np.take(np.ndarray((n,), dtype="<u4", buffer=padded, offset=0, strides=(1,)), ends)
    c1 = win >> 23  # byte e-1 continues into e (bit 23), then byte e-2 (bit 15), then byte e-3 (bit 7)
    c1 &= 1
    c2 = win >> 15
    c2 &= c1
    vals = win >> 10  # byte e's 7 bits at 14-20, e-1's at 7-13, e-2's at 0-6
    vals &= 0x7F << 14
    part = win >> 9
    part &= 0x7F << 7
    vals |= part
    np.right_shift(win, 8, out=part)
    part &= 0x7F
    vals |= part
    np.right_shift(win, 7, out=part)
    part &= c2
    long = np.flatnonzero(part != 0)  # bytes e-1, e-2, e-3 all continue: 4 bytes or more
    c1 += c2
    c1 *= 7
    np.subtract(14, c1, out=c1)
    vals >>= c1  # 1 byte: shift 14, 2 bytes: 7, 3 bytes: 0
    long_vals = np.zeros(len(long), np.uint64)
    if len(long):
        e = ends[long]
        prev = np.where(long > 0, ends[np.maximum(long - 1, 0)], -1)
        nbytes = e - prev
        if nbytes.max() > 10:
            raise NoFastPath("varint longer than 10 bytes")
        for k in range(int(nbytes.max())):
            byte = (buf[np.maximum(e - k, 0)] & 0x7F).astype(np.uint64)
            long_vals = np.where(nbytes > k, (long_vals << np.uint64(7)) | byte, long_vals)
    return Varints(vals, ends, long, long_vals)


def _layout(v: Varints, f: int, last: int, end_byte: int, fields: dict[int, tuple[str, int, bool]]) -> _Layout:
    """Walk one message's varints [f, last) (its bytes end at end_byte, exclusive)."""
    out = _Layout([], {}, {})
    i = f
    while i < last:
        if i + 1 >= last:
            raise NoFastPath("field without a value")
        tag = v.value(i)
        number, wire = tag >> 3, tag & 7
        if number not in fields:
            raise NoFastPath(f"unknown field {number}")
        name, _, repeated = fields[number]
        if name in out.scalars or name in out.packed:
            raise NoFastPath(f"field {name} twice")
        out.tags.append((i - f, tag))
        if wire == 0 and not repeated:
            out.scalars[name] = i + 1 - f
            i += 2
        elif wire == 2 and repeated:
            payload_last = int(v.ends[i + 1]) + v.value(i + 1)  # the payload's last byte
            j = int(np.searchsorted(v.ends, payload_last, "right"))
            if payload_last >= end_byte or int(v.ends[j - 1]) != payload_last:
                raise NoFastPath("length-delimited field does not end on a varint")
            out.packed[name] = (i + 2 - f, j - f, i + 1 - f)
            i = j
        else:
            raise NoFastPath(f"field {name}: wire type {wire}")
    return out


def decode_varint_messages(buf: np.ndarray, starts: np.ndarray, lengths: np.ndarray, schema: Any
                           ) -> tuple[dict[str, np.ndarray], dict[str, tuple[np.ndarray, np.ndarray]]]:
    """Decode protobuf messages made only of varint fields (scalars and packed repeated), all at once.

    Returns (scalar field -> value per message (uint64; 0 where absent, as protobuf), repeated field -> (values
    of every message concatenated (uint32; for sint fields the int32 bit pattern, zigzag undone), count per
    message)). NoFastPath for anything unexpected (a wire type other than varint / length-delimited, an unknown or
    repeated-twice field, a packed value of more than 3 bytes)."""
    fields = _fields(schema)
    m = len(starts)
    scalars = {name: np.zeros(m, np.uint64) for name, _, rep in fields.values() if not rep}
    if not m or not len(buf):
        return scalars, {name: (np.zeros(0, np.uint32), np.zeros(m, np.int64))
                         for name, _, rep in fields.values() if rep}
    v = split_varints(buf)
    ends, vals = v.ends, v.vals
    stops = starts + lengths
    first = np.searchsorted(ends, starts)  # the first varint ending at or after the message's first byte
    last = np.searchsorted(ends, stops)  # exclusive
    for at, byte in ((first, starts), (last, stops)):  # the varint before each boundary ends just before it
        if np.any(np.where(at > 0, ends[np.maximum(at - 1, 0)], -1) != byte - 1):
            raise NoFastPath("message does not start and end on a varint")
    # messages with the same number of varints share a layout (a block's count fixes its packed fields' varints):
    # one Python walk per layout, then every message of it checked and sliced as a matrix
    nvar = last - first
    ordered = np.sort(nvar)
    kinds = ordered[np.flatnonzero(np.diff(ordered, prepend=-1))]
    if len(kinds) > 64:
        raise NoFastPath("too many message layouts")
    reps = {name: kind for name, kind, rep in fields.values() if rep}
    counts = {name: np.zeros(m, np.int64) for name in reps}
    is_scalar = np.zeros(len(vals), bool)  # where a long varint may stand
    groups = []
    for k in kinds.tolist():
        who = np.flatnonzero(nvar == k)
        layout = _layout(v, int(first[who[0]]), int(last[who[0]]), int(stops[who[0]]), fields)
        base = first[who]
        if len(who) > 1 and np.all(np.diff(base) == k):  # consecutive messages: the matrix is a view
            mat = vals[base[0]:base[0] + len(who) * k].reshape(len(who), k)
        else:
            mat = vals[base[:, None] + np.arange(k)]  # (messages, varints) of this layout
        pos, tags = zip(*layout.tags, strict=True) if layout.tags else ((), ())
        if not np.array_equal(mat[:, list(pos)], np.broadcast_to(np.array(tags, np.uint32), (len(who), len(pos)))):
            raise NoFastPath("messages of one size with different fields")
        packed = [(name, a, b) for name, (a, b, _) in layout.packed.items()]
        full = [(a, b) for _, a, b in packed if b > a]
        if full:  # a packed field's length varint is the byte span of its values
            fa, fb = (np.array(x) for x in zip(*full, strict=True))
            span = ends[base[:, None] + (fb - 1)] - ends[base[:, None] + (fa - 1)]
            if not np.array_equal(span, mat[:, fa - 1]):
                raise NoFastPath("packed field length differs from its values")
        if any(b == a for _, a, b in packed) and np.any(mat[:, [a - 1 for _, a, b in packed if b == a]]):
            raise NoFastPath("empty packed field with a length")
        for name, a, b in packed:
            counts[name][who] = b - a
        for name, p in layout.scalars.items():
            scalars[name][who] = mat[:, p]
            is_scalar[base + p] = True
            if len(v.long):  # the exact values of the long ones
                at = base + p
                j = np.minimum(np.searchsorted(v.long, at), len(v.long) - 1)
                hit = v.long[j] == at
                scalars[name][who[hit]] = v.long_vals[j[hit]]
        groups.append((who, mat, layout))
    if len(v.long) and not np.all(is_scalar[v.long]):
        raise NoFastPath("a tag, length or packed value of more than 3 bytes")
    out = {}
    for name, kind in reps.items():
        count = counts[name]
        parts = [(who, mat[:, layout.packed[name][0]:layout.packed[name][1]]) for who, mat, layout in groups
                 if name in layout.packed]
        if len(parts) == 1 and len(parts[0][0]) == m:
            values = np.ascontiguousarray(parts[0][1]).ravel()
        else:
            offs = np.cumsum(count) - count
            values = np.zeros(int(count.sum()), np.uint32)
            for who, block in parts:
                values[(offs[who][:, None] + np.arange(block.shape[1])).ravel()] = block.ravel()
        if kind in (_F.TYPE_SINT32, _F.TYPE_SINT64):
            sign = values & 1
            np.negative(sign, out=sign)
            values = values >> 1
            values ^= sign
        out[name] = (values, count)
    return scalars, out


def sample_blocks(found: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]], summary: Any, channel: Any,
                  dtype: np.dtype) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray], np.ndarray]:
    """The /fin/samples blocks of a file (`found` by `indexed`): (block scalars: first_index, t0_us, period_us
    (uint64 per block), sample field of `dtype` -> values of every block in file order (of its type in dtype),
    samples per block). NoFastPath where the blocks are not uniform (a field's count differs from the others') or a
    value does not fit its field's type (the library path then says what it says)."""
    schema = summary.schemas.get(channel.schema_id)
    if schema is None or schema.encoding != "protobuf" or channel.message_encoding != "protobuf":
        raise NoFastPath("not a protobuf channel")
    buf, starts, lengths = found[channel.id]
    scalars, repeated = decode_varint_messages(buf, starts, lengths, schema)
    names = dtype.names or ()
    if any(n not in repeated for n in names) or any(k not in scalars for k in ("first_index", "t0_us", "period_us")):
        raise NoFastPath("sample block fields differ")
    count = repeated[names[0]][1]
    if any(not np.array_equal(repeated[n][1], count) for n in names):
        raise NoFastPath("sample fields of different lengths in one block")
    values = {}
    for n in names:
        raw = repeated[n][0]
        kind = dtype[n]
        if kind.kind == "i":
            raw = raw.view(np.int32)
        info = np.iinfo(kind)
        if len(raw) and (int(raw.min()) < info.min or int(raw.max()) > info.max):
            raise NoFastPath(f"a {n} value out of its type's range")
        values[n] = raw.astype(kind)
    return scalars, values, count


def decode_each(found: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]], summary: Any, channels: list[Any]
                ) -> list[tuple[str, Any, int]]:
    """(topic, decoded protobuf message, 0) of every message of the given channels (found by `indexed`), per
    channel in file order."""
    out = []
    for ch in channels:
        schema = summary.schemas.get(ch.schema_id)
        if schema is None or schema.encoding != "protobuf" or ch.message_encoding != "protobuf":
            raise NoFastPath("not a protobuf channel")
        parse: Callable[[bytes], Any] = message_class(schema).FromString
        buf, starts, lengths = found[ch.id]
        raw = buf.tobytes()
        out += [(ch.topic, parse(raw[s:s + n]), 0) for s, n in zip(starts.tolist(), lengths.tolist(), strict=True)]
    return out
