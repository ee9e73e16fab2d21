"""Arguments every process shares: --lcm-url and --model."""

from __future__ import annotations

import argparse

from quickster_hil import lcm_url
from quickster_hil.robot import DEFAULT_MODEL


def _url(text: str) -> str:
    try:
        return str(lcm_url.parse(text))
    except lcm_url.BadUrl as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _local_url(text: str) -> str:
    try:
        return str(lcm_url.require_local(text))
    except lcm_url.BadUrl as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def add_common(parser: argparse.ArgumentParser, private_bus: bool = False) -> None:
    """private_bus: the command runs a whole stack (run, demo), on a bus of its own unless told."""
    if private_bus:
        parser.add_argument("--lcm-url", type=_local_url, default=None,
                            help="LCM URL, loopback only (default: $QUICKSTER_LCM_URL, else a private "
                                 "bus: a free port of its own)")
    else:
        parser.add_argument("--lcm-url", type=_url, default=lcm_url.default_url(),
                            help=f"LCM URL (default: ${lcm_url.URL_ENV} or LCM's {lcm_url.DEFAULT_URL})")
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
