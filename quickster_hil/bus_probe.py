"""Who is on a bus: listen for a moment and name the publishers heard, per channel.

The launcher listens before it starts anything on a URL it was given, and refuses to start when
the bus is in use; the names come from the senders' heartbeats (process and pid) or, for a
sender of ours without one, from the pid its publisher id carries.
"""

from __future__ import annotations

import time
from collections import Counter, defaultdict

import lcmtypes
from quickster_hil import channels, integrity
from quickster_hil.bus import Bus
from quickster_hil.codec import codec_for


def listen(bus: Bus, seconds: float) -> dict[str, Counter]:
    """{channel: Counter(publisher name)} of every message heard within `seconds` of wall time."""
    seen: dict[str, Counter] = defaultdict(Counter)
    ids: dict[str, Counter] = defaultdict(Counter)
    names: dict[int, str] = {}

    def on_any(channel: str, data: bytes) -> None:
        publisher = integrity.header(data)[1] if len(data) >= integrity.MIN_SIZE else 0
        ids[channel][publisher] += 1
        if channel == channels.HEARTBEAT:
            try:
                beat = codec_for(lcmtypes.heartbeat_t).decode(data)
                names[beat.publisher_id] = f"{beat.process} (pid {beat.pid})"
            except Exception:  # noqa: BLE001 - not a heartbeat of ours: named by its id
                pass

    subscription = bus.lc.subscribe(".*", on_any)
    try:
        deadline = time.monotonic() + seconds
        while (left := deadline - time.monotonic()) > 0:
            if bus.wait_readable(left):
                bus.drain()
    finally:
        bus.lc.unsubscribe(subscription)
    for channel, counts in ids.items():
        for publisher, n in counts.items():
            seen[channel][_name(publisher, names)] += n
    return dict(seen)


def _name(publisher_id: int, names: dict[int, str]) -> str:
    if publisher_id == 0:
        return "an unidentified sender"
    return names.get(publisher_id) or f"pid {integrity.pid_of(publisher_id)} (publisher {publisher_id:#x})"


def describe_traffic(seen: dict[str, Counter]) -> str:
    """'ROBOT_STATE (412 from sim (pid 4242)); HEARTBEAT (...)'."""
    parts = []
    for channel in sorted(seen):
        who = ", ".join(f"{n} from {name}" for name, n in seen[channel].most_common())
        parts.append(f"{channel} ({who})")
    return "; ".join(parts)


def heartbeat_rejections(beat) -> dict[str, dict[str, int]]:
    """{CHANNEL: {reason: count}} from a heartbeat_t."""
    out: dict[str, dict[str, int]] = {}
    for channel, reason, n in zip(beat.rejection_channel, beat.rejection_reason, beat.rejection_count):
        out.setdefault(channel, {})[reason] = int(n)
    return out
