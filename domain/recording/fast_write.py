"""The recorder's MCAP writer: mcap's Writer with a lean add_message (the same bytes, a few times less CPU).

mcap's add_message builds a Message record object and writes it field by field through a RecordBuilder (six
struct.pack calls and a seek back for the length); a gait recording adds ~1,500 messages per simulated minute, so
that was the recorder's largest cost. FastWriter.add_message packs the record header in one struct call into the
open chunk's buffer and keeps exactly the bookkeeping mcap keeps (statistics, the chunk's time range and message
index; each chunk's message index records written with one struct call), so the file is byte-for-byte the one
mcap writes (tests/domain/test_fast_write.py compares them). Written
against mcap 1.6 (constraints.txt); without chunking it falls back to mcap's own method.
"""

from __future__ import annotations

import struct

from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import MessageIndex
from mcap.writer import Writer

_MESSAGE = struct.Struct("<BQHIQQ")  #: opcode, record length, channel id, sequence, log time, publish time
_OP_MESSAGE = 0x05
_FIXED = 2 + 4 + 8 + 8  #: the record's bytes before its data


class _MessageIndex(MessageIndex):
    """mcap's MessageIndex record, written with one struct call for all its (log time, offset) pairs."""

    def write(self, stream: RecordBuilder) -> None:
        stream.start_record(Opcode.MESSAGE_INDEX)
        stream.write2(self.channel_id)
        stream.write4(len(self.records) * 16)
        stream.write(struct.pack(f"<{2 * len(self.records)}Q", *(v for pair in self.records for v in pair)))
        stream.finish_record()


class FastWriter(Writer):
    """mcap.writer.Writer whose add_message writes the same record with less Python per message."""

    def add_message(self, channel_id: int, log_time: int, data: bytes, publish_time: int, sequence: int = 0) -> None:
        """As mcap.writer.Writer.add_message (same record, statistics and indexes)."""
        builder = self._Writer__chunk_builder  # type: ignore[attr-defined]
        if builder is None:
            super().add_message(channel_id, log_time, data, publish_time, sequence)
            return
        stats = self._Writer__statistics  # type: ignore[attr-defined]
        if stats.message_count == 0:
            stats.message_start_time = log_time
        else:
            stats.message_start_time = min(log_time, stats.message_start_time)
        stats.message_end_time = max(log_time, stats.message_end_time)
        stats.channel_message_counts[channel_id] += 1
        stats.message_count += 1
        if builder.num_messages == 0:
            builder.message_start_time = log_time
        else:
            builder.message_start_time = min(builder.message_start_time, log_time)
        builder.message_end_time = max(builder.message_end_time, log_time)
        index = builder.message_indices.get(channel_id)
        if index is None:
            index = builder.message_indices[channel_id] = _MessageIndex(channel_id=channel_id, records=[])
        buffer = builder.record_writer._buffer
        index.records.append((log_time, buffer.tell()))
        builder.num_messages += 1
        buffer.write(_MESSAGE.pack(_OP_MESSAGE, _FIXED + len(data), channel_id, sequence, log_time, publish_time))
        buffer.write(data)
        if buffer.tell() > self._Writer__chunk_size:  # type: ignore[attr-defined]
            self._Writer__finalize_chunk()  # type: ignore[attr-defined]
