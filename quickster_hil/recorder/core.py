"""The pure conversion core shared by the live recorder and the offline rebuild.

Feed it bus events `(channel, raw bytes, receive time)`; it decodes them (counting and skipping
the undecodable ones), puts each message on the `sim_time` timeline at its `utime`, and logs it
into the given RecordingStream. It never opens sockets or files and never reads a clock: the
same events give the same recording, live or rebuilt from an lcm-logger log.

Time: a message is placed at its own `utime`, except that JOINT_COMMAND is placed at the
`state_utime` it answers (its own utime is the controller's clock), WALKING_COMMAND and
SIM_DISTURBANCE ("0 or a past utime means at once") no earlier than the bus time (the latest
utime of the robot-clock channels below), and CONTROLLER_ARM (stamped on its sender's clock),
messages with utime <= 0 and those that cannot be decoded at the bus time.
Receive times are kept in the per-channel statistics only (they differ between the recorder
and lcm-logger, so logging them would make the live and rebuilt recordings differ).

Integrity: a message that fails its CRC, repeats a (publisher, seq), or on a robot-clock channel
(or JOINT_COMMAND, by the state it answers) comes from a second live publisher, is not drawn. It stays in the LCM log;
the recording counts it per reason (/bus/rejected/CHANNEL/REASON) and flags it with an event.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import rerun as rr

from quickster_hil import channels, integrity
from quickster_hil.bus import ChannelStats
from quickster_hil.codec import codec_for
from quickster_hil.integrity import Reason, ReplayGuard
from quickster_hil.streams import StreamGate
from quickster_hil.model import RobotModel, load_model
from quickster_hil.recorder import control_channels, paths, robot_channels
from quickster_hil.recorder.context import Context, make_context
from quickster_hil.recorder.events import WARN

HANDLERS: dict[str, Callable[[Context, object, int], None]] = {
    channels.ROBOT_STATE: robot_channels.on_robot_state,
    channels.SIM_TRUTH: robot_channels.on_sim_truth,
    channels.STATE_ESTIMATE: robot_channels.on_state_estimate,
    channels.JOINT_COMMAND: robot_channels.on_joint_command,
    channels.CONTROLLER_STATUS: control_channels.on_controller_status,
    channels.WALKING_COMMAND: control_channels.on_walking_command,
    channels.SIM_DISTURBANCE: control_channels.on_sim_disturbance,
    channels.HEARTBEAT: control_channels.on_heartbeat,
    channels.CONTROLLER_ARM: control_channels.on_controller_arm,
}
SENDER_CLOCK_CHANNELS = (channels.CONTROLLER_ARM,)  # utime on the sender's clock: placed at the bus time
AT_ONCE_CHANNELS = (channels.WALKING_COMMAND, channels.SIM_DISTURBANCE)
CLOCK_CHANNELS = (channels.ROBOT_STATE, channels.SIM_TRUTH, channels.STATE_ESTIMATE,
                  channels.CONTROLLER_STATUS)  # utime on the robot's clock: these move the bus time


@dataclass(frozen=True)
class ConverterConfig:
    flush_messages: int = 5000  # messages converted between flushes of the buffered rows
    flush_sim_s: float = 1.0  # s of sim time between flushes
    pose_rate_hz: float = 60.0  # 3D drawing rate (robot, points, arrows)


class Converter:
    """Bus events in, Rerun recording out. Call `close()` at the end (flushes the series)."""

    def __init__(self, rec: rr.RecordingStream, robot: RobotModel | None = None,
                 config: ConverterConfig = ConverterConfig()):
        rec.set_log_time_enabled(False)  # the only timeline is sim_time
        self.config = config
        self.ctx = make_context(rec, robot or load_model(), config.pose_rate_hz)
        self.stats: dict[str, ChannelStats] = {}
        self.replays: dict[str, ReplayGuard] = {}
        self.gates = {ch: StreamGate() for ch in (*CLOCK_CHANNELS, channels.JOINT_COMMAND)}
        self.unknown_channels: dict[str, int] = {}
        self.bus_utime = 0  # latest robot-clock utime converted [us] (the recorder's heartbeat utime)
        self._last_flush_utime = 0
        self._messages_since_flush = 0
        self.ctx.scene.log_static()
        self.log_config_file(self.ctx.robot.files.config_path, name=f"robot_{self.ctx.robot.files.config_path.name}")

    # ---- events in ----------------------------------------------------------------------------
    def feed(self, channel: str, data: bytes, receive_time: float) -> None:
        """Convert one bus event (receive_time: the receiver's clock, s; kept in stats only)."""
        msg_type = channels.TYPES.get(channel)
        if msg_type is None:
            self._unknown(channel, receive_time)
            return
        stats = self.stats.setdefault(channel, ChannelStats())
        codec = codec_for(msg_type)
        reason = integrity.check(data, codec.fingerprint)
        if reason:
            self._bad(channel, stats, reason, "bytes do not match their CRC-32" if reason == Reason.CRC
                      else "too short or wrong fingerprint")
            return
        try:
            msg = codec.decode(data)
        except Exception as exc:  # noqa: BLE001 - any failure to decode is a bad message
            self._bad(channel, stats, Reason.MALFORMED, f"{type(exc).__name__}: {exc}")
            return
        reason = self._screen(channel, msg, receive_time, stats)
        if reason:
            self._bad(channel, stats, reason, f"publisher {msg.publisher_id:#x}, seq {msg.seq}, utime {msg.utime}")
            return
        utime = self._message_time(channel, msg)
        stats.received += 1
        stats.last_receive_wall = receive_time
        self.ctx.series.add(("count", channel), (paths.channel_count(channel),), utime, (stats.received,))
        try:
            HANDLERS[channel](self.ctx, msg, utime)
        except Exception as exc:  # noqa: BLE001 - a strange message must not stop the recording
            self._conversion_failed(channel, stats, exc, utime)
        self.ctx.latest[channel] = msg
        self._maybe_flush()

    def _message_time(self, channel: str, msg) -> int:
        utime = int(msg.state_utime if channel == channels.JOINT_COMMAND else msg.utime)
        if channel in SENDER_CLOCK_CHANNELS:
            return self.bus_utime
        if channel in AT_ONCE_CHANNELS:
            return max(utime, self.bus_utime)
        if utime <= 0:
            return self.bus_utime
        if channel in CLOCK_CHANNELS and utime > self.bus_utime:
            self.bus_utime = utime
        return utime

    def _unknown(self, channel: str, receive_time: float) -> None:
        count = self.unknown_channels.get(channel, 0) + 1
        self.unknown_channels[channel] = count
        stats = self.stats.setdefault(channel, ChannelStats())
        stats.received, stats.last_receive_wall = count, receive_time
        self.ctx.series.add(("unknown", channel), (paths.unknown_channel_count(channel),), self.bus_utime, (count,))
        if count == 1:
            self.ctx.events.text(paths.EVENT_BUS, self.bus_utime, f"unknown channel {channel} (counted, not decoded)")

    def _screen(self, channel: str, msg, receive_time: float, stats: ChannelStats) -> str:
        """'' if the message is drawn, else the Reason it is only counted and flagged. Of one
        stream's messages a repeated utime is drawn (a lockstep sim's re-sent tick, a second
        status for one tick) and a restarted clock's are drawn and counted as `pending`."""
        if msg.publisher_id == 0:
            return Reason.UNSIGNED
        if not self.replays.setdefault(channel, ReplayGuard()).fresh(msg.publisher_id, msg.seq):
            return Reason.REPLAY
        gate = self.gates.get(channel)
        if gate is None:
            return ""
        utime = msg.state_utime if channel == channels.JOINT_COMMAND else msg.utime
        verdict = gate.offer(msg.publisher_id, utime, receive_time)
        if verdict == Reason.PENDING:
            stats.rejected[Reason.PENDING] += 1
        return Reason.FOREIGN if verdict == Reason.FOREIGN else ""

    def _bad(self, channel: str, stats: ChannelStats, reason: str, detail: str) -> None:
        stats.rejected[reason] += 1
        count = stats.rejected[reason]
        stats.last_error = f"{reason}: {detail}"[:200]
        self.ctx.series.add(("rejected", channel, reason), (paths.channel_rejected(channel, reason),), self.bus_utime,
                            (count,))
        if reason in (*Reason.INTEGRITY, Reason.UNSIGNED):
            self.ctx.series.add(("decode_errors", channel), (paths.channel_decode_errors(channel),), self.bus_utime,
                                (stats.decode_errors,))
        if count & (count - 1) == 0 and reason != Reason.REPEAT:  # 1, 2, 4, 8...: never floods
            self.ctx.events.text(paths.EVENT_BUS, self.bus_utime, f"{channel}: message #{count} not drawn "
                                 f"({stats.last_error})", WARN)

    def _conversion_failed(self, channel: str, stats: ChannelStats, exc: Exception, utime: int) -> None:
        stats.last_error = f"{type(exc).__name__}: {exc}"[:200]
        self.ctx.events.text(paths.EVENT_BUS, utime, f"{channel}: message not drawn ({stats.last_error})", WARN)

    # ---- output -------------------------------------------------------------------------------
    def _maybe_flush(self) -> None:
        self._messages_since_flush += 1
        if (self._messages_since_flush >= self.config.flush_messages
                or self.bus_utime - self._last_flush_utime >= self.config.flush_sim_s * 1e6):
            self.flush()

    def flush(self) -> None:
        """Send every buffered row. Called at points fixed by the stream (message count, sim
        time) so a rebuild chunks like the live recording; a live viewer may also call it on a
        wall-clock timer (same rows, different chunks)."""
        self.ctx.series.flush()
        self._last_flush_utime = self.bus_utime
        self._messages_since_flush = 0

    def log_config_file(self, path: str | Path, name: str | None = None) -> None:
        """A run's (resolved) config file as a static text document under /config."""
        path = Path(path)
        text = f"`{path}`\n\n```toml\n{path.read_text()}\n```\n"
        self.ctx.rec.log(paths.config_document(name or path.name),
                         rr.TextDocument(text, media_type=rr.MediaType.MARKDOWN), static=True)

    def counts(self) -> dict[str, dict[str, int]]:
        """{CHANNEL: {count, decode_errors}} as in summary.json `messages`."""
        return {ch: {"count": s.received, "decode_errors": s.decode_errors} for ch, s in sorted(self.stats.items())}

    def close(self) -> None:
        self.flush()
