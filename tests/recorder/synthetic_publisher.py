"""Test helper process: publish the synthetic run (every channel, 1 kHz of utime) over real LCM.

    python tests/recorder/synthetic_publisher.py --lcm-url URL --duration-s 60 [--speed 4]
        [--bad 10] [--unknown 5] [--fall-at-s S] [--push-at-s S]

--speed: sim seconds per wall second (0 = as fast as the encoder goes, like an unthrottled
lockstep loop). --bad N: N malformed ROBOT_STATE payloads spread over the run; --unknown N:
N messages on a channel the recorder does not know. Prints one JSON line with what it sent.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections import Counter
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import lcm  # noqa: E402

from quickster_hil.integrity import Sealer  # noqa: E402
from synthetic_stream import BAD_ROBOT_STATE, UNKNOWN_CHANNEL, SyntheticRun  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--lcm-url", required=True)
    parser.add_argument("--duration-s", type=float, default=10.0)
    parser.add_argument("--speed", type=float, default=0.0, help="sim s per wall s (0: unthrottled)")
    parser.add_argument("--bad", type=int, default=0)
    parser.add_argument("--unknown", type=int, default=0)
    parser.add_argument("--push-at-s", type=float, default=2.0)
    parser.add_argument("--fall-at-s", type=float, default=None)
    args = parser.parse_args()
    run = SyntheticRun(duration_s=args.duration_s, push_at_s=args.push_at_s, fall_at_s=args.fall_at_s)
    lc, sealer = lcm.LCM(args.lcm_url), Sealer()
    sent: Counter = Counter()
    n = run.num_ticks
    bad_ticks = {int((i + 0.5) * n / args.bad) for i in range(args.bad)} if args.bad else set()
    unknown_ticks = {int((i + 0.5) * n / args.unknown) for i in range(args.unknown)} if args.unknown else set()
    start = time.monotonic()
    for k in range(n):
        if args.speed > 0:
            delay = start + run.utime(k) * 1e-6 / args.speed - time.monotonic()
            if delay > 0:
                time.sleep(delay)
        for channel, msg in run.messages(k):
            lc.publish(channel, sealer.encode(channel, msg))
            sent[channel] += 1
        if k in bad_ticks:
            lc.publish("ROBOT_STATE", BAD_ROBOT_STATE)
            sent["ROBOT_STATE (bad)"] += 1
        if k in unknown_ticks:
            lc.publish(UNKNOWN_CHANNEL, b"opaque")
            sent[UNKNOWN_CHANNEL] += 1
    wall = time.monotonic() - start
    print(json.dumps({"sent": dict(sent), "last_utime": run.utime(n - 1), "wall_s": wall, "pid": os.getpid()}),
          flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
