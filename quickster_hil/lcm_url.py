"""LCM URLs: parsing with clear errors, the loopback-only rule, and private buses for runs.

A run (`quickster-hil run`, `demo`, every sweep point) gets a bus of its own unless it is given
one: the loopback multicast group on a port that no other run holds and no socket on this
machine is bound to. A port is held by an exclusive `flock` on a file in LOCK_DIR for as long
as the run's launcher lives (the kernel releases it when the process ends, however it ends),
so runs started at the same moment never share a port. Standalone processes keep the robot
bus default ($QUICKSTER_LCM_URL, else LCM's own default URL).
"""

from __future__ import annotations

import fcntl
import ipaddress
import os
import random
import tempfile
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import parse_qsl, urlsplit

DEFAULT_GROUP = "239.255.76.67"  # LCM's default multicast group
DEFAULT_PORT = 7667  # LCM's default port
DEFAULT_URL = f"udpm://{DEFAULT_GROUP}:{DEFAULT_PORT}?ttl=0"  # loopback only (ttl=0)
URL_ENV = "QUICKSTER_LCM_URL"
# Private buses: below Linux's ephemeral range (32768-60999), where the tests' own ports come from.
PRIVATE_PORTS = range(20000, 30000)
LOCK_DIR = Path(tempfile.gettempdir()) / "quickster-hil-buses"
KNOWN_OPTIONS = {"ttl", "recv_buf_size"}


class BadUrl(ValueError):
    """An LCM URL that cannot be used, with the reason."""


@dataclass(frozen=True)
class LcmUrl:
    provider: str  # "udpm"
    group: str  # multicast group address
    port: int
    ttl: int  # 0: the packets never leave this machine
    options: tuple[tuple[str, str], ...]  # every ?key=value, in order

    def __str__(self) -> str:
        query = "&".join(f"{k}={v}" for k, v in self.options)
        return f"{self.provider}://{self.group}:{self.port}" + (f"?{query}" if query else "")


def default_url() -> str:
    """The robot bus: $QUICKSTER_LCM_URL, else LCM's default group on loopback."""
    return os.environ.get(URL_ENV, DEFAULT_URL)


def url_with_port(port: int) -> str:
    """The default multicast group on another port, loopback only."""
    return f"udpm://{DEFAULT_GROUP}:{port}?ttl=0"


def parse(url: str) -> LcmUrl:
    """Parse a `udpm://GROUP:PORT?ttl=N` URL; BadUrl says what is wrong with anything else."""
    try:
        parts = urlsplit(url)
        port = parts.port
    except ValueError as exc:
        raise BadUrl(f"{url!r} is not an LCM URL ({exc})") from None
    if parts.scheme != "udpm":
        raise BadUrl(f"{url!r}: only udpm:// (UDP multicast) URLs are supported, e.g. {DEFAULT_URL}")
    try:
        group = ipaddress.IPv4Address(parts.hostname or "")
    except ValueError:
        raise BadUrl(f"{url!r}: {parts.hostname!r} is not an IPv4 multicast group address") from None
    if not group.is_multicast:
        raise BadUrl(f"{url!r}: {group} is not a multicast address (224.0.0.0/4)")
    if port is None or not 1 <= port <= 65535:
        raise BadUrl(f"{url!r}: give a port in 1-65535, e.g. udpm://{group}:{DEFAULT_PORT}?ttl=0")
    options = tuple(parse_qsl(parts.query, keep_blank_values=True, strict_parsing=False))
    unknown = sorted({k for k, _ in options} - KNOWN_OPTIONS)
    if unknown or (parts.query and not options):
        raise BadUrl(f"{url!r}: unknown option {(unknown or [parts.query])[0]!r} (known: ttl, recv_buf_size)")
    values = dict(options)
    try:
        ttl = int(values.get("ttl", "0"))
        int(values.get("recv_buf_size", "0"))
    except ValueError:
        raise BadUrl(f"{url!r}: ttl and recv_buf_size must be integers") from None
    if not 0 <= ttl <= 255:
        raise BadUrl(f"{url!r}: ttl must be in 0-255")
    return LcmUrl("udpm", str(group), port, ttl, options)


def require_local(url: str) -> LcmUrl:
    """parse(url), refusing a ttl > 0: a run's traffic must never leave this machine."""
    parsed = parse(url)
    if parsed.ttl > 0:
        raise BadUrl(f"{url!r}: ttl={parsed.ttl} sends the bus to the network; a run stays on this "
                     f"machine (use ttl=0)")
    return parsed


def udp_ports_in_use() -> set[int]:
    """Local ports of every UDP socket on this machine (this network namespace)."""
    ports = set()
    for table in ("/proc/net/udp", "/proc/net/udp6"):
        try:
            lines = Path(table).read_text().splitlines()[1:]
        except OSError:
            continue
        ports.update(int(line.split()[1].rsplit(":", 1)[1], 16) for line in lines if line.strip())
    return ports


class PrivateBus:
    """A loopback bus on a port held for this process until `release()` (or its exit)."""

    def __init__(self, port: int, lock_file):
        self.port, self._lock_file = port, lock_file
        self.url = url_with_port(port)

    def release(self) -> None:
        if self._lock_file is not None:
            self._lock_file.close()  # closing the file drops the flock
            self._lock_file = None

    def __enter__(self) -> "PrivateBus":
        return self

    def __exit__(self, *_exc) -> None:
        self.release()


def reserve_private_bus(ports: range = PRIVATE_PORTS, attempts: int = 200,
                        rng: random.Random | None = None) -> PrivateBus:
    """A port of `ports` that no run holds (flock) and no socket is bound to, held from now on."""
    rng = rng or random.SystemRandom()
    LOCK_DIR.mkdir(mode=0o777, parents=True, exist_ok=True)
    busy = udp_ports_in_use()
    for _ in range(attempts):
        port = rng.choice(ports)
        if port in busy:
            continue
        lock_file = open(LOCK_DIR / f"{port}.lock", "a+")
        try:
            fcntl.flock(lock_file, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            lock_file.close()
            continue
        if port in udp_ports_in_use():  # bound between the first look and the lock
            lock_file.close()
            continue
        lock_file.seek(0)
        lock_file.truncate()
        lock_file.write(f"{os.getpid()}\n")
        lock_file.flush()
        return PrivateBus(port, lock_file)
    raise OSError(f"no free private LCM port in {ports.start}-{ports.stop - 1} after {attempts} tries")
