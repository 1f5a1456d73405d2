"""The replay device: host bytes in, recorded device chunks out on absolute deadlines; pure (time is passed in).

Session start (HELLO, GET_STATUS, CONFIGURE) is answered from the recording's metadata and campaign file; after
CONFIGURE the recorded gaits stream in order. Each host command (type and payload; heartbeats and sequence numbers
are not compared) must be the recording's next one, else ReplayRefused names the gait and the recording. Device
frames go out re-sequenced (one clean counter; gaps inside a recording are kept) and ACK/NACK carry the host's own
sequence numbers. Chunk i is due at anchor + (log_i - log_0) / speed; a chunk held for a late host command moves
the anchor by the lateness (the device answers when asked), so deadlines never drift otherwise.
"""

from __future__ import annotations

import json
import math
from collections import deque
from dataclasses import dataclass, field

from bench.campaign import CampaignError, parse
from bench.replay.script import Chunk, Command, Script
from domain.channels import ALL_CHANNELS
from domain.gait import Gait
from protocol.framing import Frame, FrameDecoder, encode_frame
from protocol.messages import (
    PROTOCOL_MAJOR,
    PROTOCOL_MINOR,
    Ack,
    ClearFault,
    Configure,
    Estop,
    GetStatus,
    Heartbeat,
    Hello,
    Info,
    Nack,
    NackReason,
    SetGait,
    State,
    Status,
    Stop,
)

#: INFO before CONFIGURE where the recording does not say (the firmware defaults, firmware/README.md)
DEFAULT_INFO = {"sample_rate_hz": 1000, "control_rate_hz": 1000, "block_samples": 40, "watchdog_ms": 250}


class ReplayRefused(RuntimeError):
    """The host asked for something the recording does not hold; one line naming the gait and the recording."""

    def __init__(self, message: str, frame: Frame | None = None) -> None:
        super().__init__(message)
        self.frame = frame


def gait_label(g: SetGait) -> str:
    """A SET_GAIT in gait-id form without the index, e.g. f1.500_s32.5_p25_o-22.5_fwd (cycles 10)."""
    return f"{Gait.from_set_gait(g).label()} ({g.cycles} cycles)"


@dataclass
class Timing:
    """Per released stream chunk: its deadline and when it went out (both in the caller's clock, seconds)."""

    deadline: list[float] = field(default_factory=list)
    sent: list[float] = field(default_factory=list)
    rebased_s: float = 0.0  #: total schedule shift for late host commands


class ReplayMock:
    """One device session served from a Script. speed None = as fast as the host takes it."""

    def __init__(self, script: Script, speed: float | None = 1.0) -> None:
        self.script, self.speed = script, speed
        self.phase = "connect"  # connect -> stream -> end
        self.decoder = FrameDecoder()
        self.matched = 0  # recorded commands the host has sent
        self.next_chunk = 0
        self.anchor: float | None = None
        self.log0 = script.chunks[0].log_ns if script.chunks else 0
        self.replies: deque[bytes] = deque()  # synthesized answers, sent before the stream
        self.refused: str | None = None  # latched refusal (the in-process link stops serving)
        self.timing = Timing()
        self._seq = 0
        self._last: tuple[int, int] | None = None  # (gait, recorded seq) of the last recorded frame sent
        self._host_seq: dict[tuple[int, int, int], int] = {}  # (gait, type, recorded seq) -> host seq
        self._encoded: dict[int, bytes] = {}
        self._expected_config = self._configure()

    # ---------------------------------------------------------------- host -> device

    def host_bytes(self, data: bytes, now: float) -> None:
        """Take bytes the host wrote; ReplayRefused for a command the recording does not hold here."""
        for f in self.decoder.feed(data):
            if f.type != Heartbeat.TYPE:
                self._command(f, now)

    def _command(self, f: Frame, now: float) -> None:
        msg = f.message
        if self.refused is not None:
            if isinstance(msg, Stop | Estop):
                self._reply(Ack(command=f.type, command_seq=f.seq))
                return
            raise ReplayRefused(self.refused, f)
        if self.phase == "connect":
            self._connect(f, now)
            return
        cmds = self.script.commands
        if self.matched < len(cmds) and self._matches(f, cmds[self.matched]):
            rec = cmds[self.matched]
            self._host_seq[(rec.gait, rec.type, rec.seq)] = f.seq
            self.matched += 1
            self._rebase(now)
            return
        if isinstance(msg, Stop | Estop) or (self.matched >= len(cmds) and isinstance(msg, GetStatus | ClearFault)):
            self._session_reply(f)  # a device always takes STOP / ESTOP; past the recording it is idle
            return
        raise ReplayRefused(self._mismatch(f), f)

    @staticmethod
    def _matches(f: Frame, c: Command) -> bool:
        return f.type == c.type and f.payload == c.payload

    def _connect(self, f: Frame, now: float) -> None:
        msg = f.message
        if isinstance(msg, Configure):
            want = self._expected_config
            if want is not None and (msg.sample_rate_hz, msg.block_samples, msg.watchdog_ms, msg.channels) != want:
                raise ReplayRefused(
                    f"replay://{self.script.source}: the host configures {msg.sample_rate_hz} Hz, blocks of "
                    f"{msg.block_samples}, watchdog {msg.watchdog_ms} ms, channels {msg.channels:#x}; the recording "
                    f"was made with {want[0]} Hz, {want[1]}, {want[2]} ms, {want[3]:#x}: {self._rerun()}", f)
            ack = encode_frame(Ack.TYPE, self._take_seq(), Ack(command=f.type, command_seq=f.seq).encode())
            self.replies.append(ack + self._preroll(0))
            self.phase = "stream" if self.script.chunks else "end"
            self.anchor = now
            return
        if isinstance(msg, Hello | GetStatus | Stop | ClearFault):
            self._session_reply(f)
            return
        raise ReplayRefused(f"replay://{self.script.source}: the host sent {f.name} before CONFIGURE; a replay "
                            "serves a session as `finbench run` opens it (HELLO, GET_STATUS, CONFIGURE, then gaits)", f)

    def _session_reply(self, f: Frame) -> None:
        msg = f.message
        if isinstance(msg, Hello):
            self._reply(self._info())
        elif isinstance(msg, GetStatus):
            self._reply(Status(state=State.IDLE, fault_flags=0, device_time_us=0, samples_dropped=0))
        else:
            self._reply(Ack(command=f.type, command_seq=f.seq))

    def _info(self) -> Info:
        meta = self.script.metadata
        if "device_info" in meta:  # the INFO the device gave, where the recorder keeps it
            try:
                return Info.from_dict(json.loads(meta["device_info"]))
            except (ValueError, TypeError):
                pass
        major, _, minor = meta.get("protocol_version", f"{PROTOCOL_MAJOR}.{PROTOCOL_MINOR}").partition(".")
        return Info(protocol_major=int(major), protocol_minor=int(minor or 0),
                    firmware_build_id=meta.get("firmware_build_id", "replay"),
                    device_id=meta.get("device_id", "replay"), **DEFAULT_INFO)

    def _configure(self) -> tuple[int, int, int, int] | None:
        if not self.script.campaign_text:
            return None
        try:
            c = parse(self.script.campaign_text, "campaign.toml", "replay://")
        except CampaignError:
            return None
        return c.sample_rate_hz, c.block_samples, c.watchdog_ms, ALL_CHANNELS

    def _mismatch(self, f: Frame) -> str:
        src, cmds, gaits = f"replay://{self.script.source}", self.script.commands, self.script.gaits
        if self.matched >= len(cmds):
            what = gait_label(f.message) if isinstance(f.message, SetGait) else f.name
            return (f"{src}: the host asks for {what} after the recording's last gait ({len(gaits)} served: "
                    f"{self.script.describe_gaits()}); {self._rerun()}")
        expected = cmds[self.matched]
        gait = gaits[expected.gait]
        if isinstance(f.message, SetGait):
            asked = gait_label(f.message)
            holders = [g.gait_id for g in gaits if g.set_gait is not None and g.set_gait.encode() == f.payload]
            if holders:
                return (f"{src}: the host asks for gait {asked} ({holders[0]}) but the recording's next gait is "
                        f"{gait.gait_id}; a replay serves its gaits only in recorded order "
                        f"({self.script.describe_gaits()}); {self._rerun()}")
            if self.script.metadata.get("kind") == "closed-loop":  # one file: say which command, not which file
                want = SetGait.decode(expected.payload) if expected.type == SetGait.TYPE else None
                nxt = gait_label(want) if want is not None else expected.name
                return (f"{src}: the host asks for gait {asked} where the recorded loop has {nxt} (command "
                        f"{self.matched + 1} of {len(cmds)}); {self._rerun()}")
            return (f"{src}: the host asks for gait {asked}, which is not in the recording (next there: "
                    f"{gait.gait_id}; it holds {self.script.describe_gaits()}); {self._rerun()}")
        return (f"{src}: the host sent {f.name} where the recording of gait {gait.gait_id} has {expected.name}; "
                f"{self._rerun()}")

    def _rerun(self) -> str:
        """The fix for a host that does not do what the recording's host did."""
        if self.script.metadata.get("kind") == "closed-loop":
            return (f"fly the closed loop it was recorded with (`finbench status {self.script.source}` shows its "
                    "mission, cycles, models, weights, algorithm and seed)")
        return ("run the campaign it was recorded with (rest_s, settle_s, tare policy and cycles must match its "
                "campaign.toml)")

    def blocked_on(self) -> str | None:
        """When the stream waits for a host command: a line naming the command, the gait and the recording."""
        if self.phase != "stream" or self.next_chunk >= len(self.script.chunks):
            return None
        chunk = self.script.chunks[self.next_chunk]
        if chunk.needs <= self.matched:
            return None
        c = self.script.commands[self.matched]
        return (f"replay://{self.script.source}: the host did not send {c.name}, which the recording of gait "
                f"{self.script.gaits[c.gait].gait_id} has next; {self._rerun()}")

    # ---------------------------------------------------------------- device -> host

    def deadline(self, chunk: Chunk) -> float:
        """When a stream chunk is due (-inf at speed max)."""
        if self.speed is None or self.anchor is None:
            return -math.inf
        return self.anchor + (chunk.log_ns - self.log0) * 1e-9 / self.speed

    def _rebase(self, now: float) -> None:
        """A command that arrives after the chunk it releases was due moves the schedule by the lateness."""
        if self.next_chunk >= len(self.script.chunks) or self.anchor is None or self.speed is None:
            return
        chunk = self.script.chunks[self.next_chunk]
        if chunk.needs == self.matched and now > (due := self.deadline(chunk)):
            self.anchor += now - due
            self.timing.rebased_s += now - due

    def poll(self, now: float) -> tuple[bytes | None, float | None]:
        """(the next chunk if one is due now, else None; when to ask again: None = only after host input)."""
        if self.replies:
            return self.replies.popleft(), now
        if self.phase != "stream":
            return None, None
        if self.next_chunk >= len(self.script.chunks):
            self.phase = "end"
            return None, None
        chunk = self.script.chunks[self.next_chunk]
        if chunk.needs > self.matched:
            return None, None
        due = self.deadline(chunk)
        if due > now:
            return None, due
        self.next_chunk += 1
        self.timing.deadline.append(due)
        self.timing.sent.append(now)
        data = self._render(chunk)
        if self.next_chunk < len(self.script.chunks):
            nxt = self.script.chunks[self.next_chunk]
            if nxt.gait != chunk.gait and self.script.gaits[nxt.gait].preroll:
                data += self._preroll(nxt.gait)
        return data, now

    # ---------------------------------------------------------------- framing

    def _reply(self, *messages: object) -> None:
        out = b""
        for m in messages:
            if isinstance(m, bytes):
                out += m
            else:
                out += encode_frame(m.TYPE, self._take_seq(), m.encode())  # type: ignore[attr-defined]
        self.replies.append(out)

    def _take_seq(self) -> int:
        seq, self._seq = self._seq, (self._seq + 1) & 0xFF
        self._last = None
        return seq

    def _preroll(self, gait: int) -> bytes:
        pre = self.script.gaits[gait].preroll if gait < len(self.script.gaits) else []
        return b"".join(encode_frame(f.type, self._take_seq(), f.payload) for f in pre)

    def _render(self, chunk: Chunk) -> bytes:
        out = bytearray()
        for piece in chunk.pieces:
            if isinstance(piece, bytes):
                out += piece
                continue
            fno, start, end = piece
            body = self._encoded.get(fno)
            if body is None:
                body = self._encode(fno)
            out += body[min(start, len(body)):len(body) if end < 0 else min(end, len(body))]
            if end < 0:
                self._encoded.pop(fno, None)
        return bytes(out)

    def _encode(self, fno: int) -> bytes:
        f = self.script.frames[fno]
        if self._last is not None and self._last[0] == f.gait:
            seq = (self._seq - 1 + ((f.seq - self._last[1]) & 0xFF)) & 0xFF
        else:
            seq = self._seq
        self._seq = (seq + 1) & 0xFF
        self._last = (f.gait, f.seq)
        payload = f.payload
        if f.type in (Ack.TYPE, Nack.TYPE):
            payload = self._readdress(f.type, payload, f.gait)
        body = encode_frame(f.type, seq, payload)[1:-1]
        self._encoded[fno] = body
        return body

    def _readdress(self, kind: int, payload: bytes, gait: int) -> bytes:
        """ACK/NACK name the host's own sequence number of the command they answer."""
        cls = Ack if kind == Ack.TYPE else Nack
        msg = cls.decode(payload)
        host_seq = self._host_seq.get((gait, msg.command, msg.command_seq), msg.command_seq)
        if isinstance(msg, Ack):
            return Ack(command=msg.command, command_seq=host_seq).encode()
        return Nack(command=msg.command, command_seq=host_seq, reason=msg.reason, state=msg.state).encode()

    def nack(self, f: Frame) -> None:
        """Answer a refused command with NACK OUT_OF_RANGE (the pseudo-terminal server's way to refuse)."""
        self._reply(Nack(command=f.type, command_seq=f.seq, reason=NackReason.OUT_OF_RANGE, state=State.IDLE))
