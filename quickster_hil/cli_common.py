"""Arguments every process shares: --lcm-url and --model."""

from __future__ import annotations

import argparse

from quickster_hil.bus import default_url
from quickster_hil.robot import DEFAULT_MODEL


def add_common(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--lcm-url", default=default_url(),
                        help="LCM URL (default: $QUICKSTER_LCM_URL or LCM's udpm://239.255.76.67:7667?ttl=0)")
    parser.add_argument("--model", default=str(DEFAULT_MODEL),
                        help="robot MJCF file; its robot config is the .toml next to it")


def parse_overrides(items: list[str] | None) -> dict[str, object]:
    """`--set key.sub=value` pairs; values parse as TOML scalars/arrays (strings need quotes)."""
    import tomllib

    out: dict[str, object] = {}
    for item in items or []:
        key, sep, text = item.partition("=")
        if not sep:
            raise SystemExit(f"--set expects KEY=VALUE, got {item!r}")
        out[key.strip()] = tomllib.loads(f"v = {text.strip()}")["v"]
    return out
