"""`quickster-hil record --from LOG.lcm --out REC.rrd`: the recording, rebuilt offline.

The same conversion core as the live recorder, fed the log's events in order; every time in
the recording comes from message utimes, so the result matches the live recording.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Iterable

from quickster_hil.model import load_model
from quickster_hil.recorder.core import Converter, ConverterConfig
from quickster_hil.recorder.log_analysis import read_events
from quickster_hil.recorder.output import close_recording, open_recording
from quickster_hil.robot import DEFAULT_MODEL


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--from", dest="log", required=True, metavar="LOG.lcm", help="lcm-logger log")
    parser.add_argument("--out", required=True, help="the .rrd file to write")
    parser.add_argument("--model", default=str(DEFAULT_MODEL), help="robot MJCF file")
    parser.add_argument("--config-file", action="append", default=[], metavar="F",
                        help="a resolved config file of the run, shown as a document (repeatable)")


def rebuild(log: str | Path, out: str | Path, model: str | Path | None = None,
            config_files: Iterable[str | Path] = (), config: ConverterConfig = ConverterConfig()) -> Converter:
    """Convert every event of `log` into the recording `out`; returns the converter (counts)."""
    rec = open_recording(out)
    converter = Converter(rec, load_model(model), config)
    for path in config_files:
        converter.log_config_file(path)
    for channel, data, receive_time in read_events(log):
        converter.feed(channel, data, receive_time)
    converter.close()
    close_recording(rec)
    return converter


def main(args: argparse.Namespace) -> int:
    if not Path(args.log).is_file():
        print(f"record: {args.log}: no such log file", file=sys.stderr)
        return 2
    converter = rebuild(args.log, args.out, args.model, args.config_file)
    for channel, count in converter.counts().items():
        print(f"  {channel:<20} {count['count']:>9} messages  {count['decode_errors']:>5} undecodable")
    print(f"wrote {args.out}  (open it with: rerun {args.out})")
    return 0
