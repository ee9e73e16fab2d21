"""`quickster-hil bus-check`: is this a robot bus the controller may be connected to?

    quickster-hil bus-check --lcm-url URL [--model M] [--duration 2] [--rate-hz 1000]

Listens to ROBOT_STATE for --duration seconds (wall) and checks, naming every failure:
received (some ROBOT_STATE arrived), decoded (every message decodes as robot_state_t), rate
(within ±--rate-tolerance of --rate-hz on the robot's clock, utime; the arrival rate within
±50 %), utime (strictly increasing), joint names (the model's, in its order), joint values
(finite, in range), IMU orientation (finite unit quaternion), gyro (finite, in range),
accelerometer (finite; at rest its mean |f| is g within --accel-tolerance), foot wrenches
(6 finite values per foot). Exit code 0 if all pass, 1 if not.

The same checks (`check_robot_states`) gate the controller's arming (controller/node.py).
Run it with the robot at rest (hanging or standing in its driver's damping): the accelerometer
check assumes so. On a lockstep sim the rate is the stack's pace, not the robot's.
"""

from __future__ import annotations

import argparse
import math
import select
import sys
import time
from dataclasses import dataclass
from typing import Callable, Sequence

import lcm
import numpy as np

import lcmtypes
from quickster_hil import channels, validate
from quickster_hil.cli_common import add_common

GRAVITY = 9.81  # m/s^2


class NoRobotState(TimeoutError):
    """No ROBOT_STATE arrived on the bus before the deadline."""


@dataclass(frozen=True)
class Limits:
    rate_hz: float = 1000.0  # Hz, expected ROBOT_STATE rate
    rate_tolerance: float = 0.1  # fraction of rate_hz, on the robot's clock (utime)
    arrival_tolerance: float = 0.5  # fraction of rate_hz, of the arrival rate on our wall clock
    accel_tolerance: float = 1.0  # m/s^2, allowed | mean |f| − g | at rest
    quat_tolerance: float = 0.01  # allowed | |q| − 1 |


@dataclass(frozen=True)
class Check:
    name: str
    passed: bool
    detail: str


def _per_message(name: str, msgs: Sequence, problem: Callable[[object], str], ok_detail: str) -> Check:
    """Apply `problem(msg)` ("" = fine) to each message; report how many failed and the first why."""
    failures = [(i, p) for i, p in ((i, problem(m)) for i, m in enumerate(msgs)) if p]
    if not failures:
        return Check(name, True, ok_detail)
    i, why = failures[0]
    return Check(name, False, f"{len(failures)} of {len(msgs)} messages: {why} (first at message {i})")


def _bad_values(values, what: str, limit: float, size: int | None = None) -> str:
    a = np.asarray(values, dtype=float)
    if size is not None and a.size != size:
        return f"{what} has {a.size} entries, expected {size}"
    if not np.all(np.isfinite(a)):
        return f"{what} is not finite"
    if a.size and np.max(np.abs(a)) > limit:
        return f"{what} = {a.flat[np.argmax(np.abs(a))]:g} out of range (|x| <= {limit:g})"
    return ""


def _names_problem(names: tuple[str, ...]) -> Callable[[object], str]:
    def problem(m) -> str:
        if tuple(m.joint_name) == names:
            return ""
        missing = [n for n in names if n not in m.joint_name]
        extra = [n for n in m.joint_name if n not in names]
        if missing or extra:
            return f"missing {missing[:3]}, unexpected {extra[:3]}"
        return f"{len(m.joint_name)} names in a different order than the model"
    return problem


def _joint_values_problem(m) -> str:
    n = m.num_joints
    return (_bad_values(m.q, "q", validate.MAX_ABS_JOINT_ANGLE, n)
            or _bad_values(m.qd, "qd", validate.MAX_ABS_JOINT_VELOCITY, n)
            or _bad_values(m.tau_measured, "tau_measured", validate.MAX_ABS_TORQUE, n))


def _quat_problem(tolerance: float) -> Callable[[object], str]:
    def problem(m) -> str:
        bad = _bad_values(m.imu_quat_wxyz, "imu_quat_wxyz", 2.0, 4)
        if bad:
            return bad
        norm = math.sqrt(sum(x * x for x in m.imu_quat_wxyz))
        return "" if abs(norm - 1.0) <= tolerance else f"imu_quat_wxyz has norm {norm:.3f}, not 1"
    return problem


def _wrench_problem(m) -> str:
    return (_bad_values(m.wrench_left_in_sole, "wrench_left_in_sole", validate.MAX_ABS_FORCE, 6)
            or _bad_values(m.wrench_right_in_sole, "wrench_right_in_sole", validate.MAX_ABS_FORCE, 6))


def rate_check(utimes_us: Sequence[int], arrival_s: Sequence[float], limits: Limits) -> Check:
    """The robot's publishing rate against the expected one.

    rate = (n − 1) / (utime_n − utime_1) [Hz], on the robot's own clock: our scheduling (a
    stalled listener that then drains a burst) cannot move it, while a wrong configured rate, a
    clock not in µs and lost messages all do. The arrival rate (n − 1) / (t_n − t_1) on our wall
    clock must agree within `arrival_tolerance` (looser: it carries our jitter), so a robot
    whose clock claims 1 kHz but whose messages come slower is refused too."""
    expected = f"expected {limits.rate_hz:g} Hz ± {limits.rate_tolerance:.0%}"
    utimes_us, arrival_s = list(utimes_us), list(arrival_s)
    spans = (utimes_us[-1] - utimes_us[0] if len(utimes_us) > 1 else 0,
             arrival_s[-1] - arrival_s[0] if len(arrival_s) > 1 else 0.0)
    if min(spans) <= 0:
        return Check("rate", False, f"{len(utimes_us)} message(s): no rate ({expected})")
    rate = (len(utimes_us) - 1) / (spans[0] * 1e-6)
    arriving = (len(arrival_s) - 1) / spans[1]
    ok = (abs(rate / limits.rate_hz - 1.0) <= limits.rate_tolerance
          and abs(arriving / limits.rate_hz - 1.0) <= limits.arrival_tolerance)
    return Check("rate", ok, f"{rate:.1f} Hz on the robot's clock, {arriving:.1f} Hz arriving ({expected}, "
                             f"arriving ± {limits.arrival_tolerance:.0%})")


def accel_check(msgs: Sequence, limits: Limits, at_rest: bool) -> Check:
    bad = _per_message("accelerometer", msgs, lambda m: _bad_values(m.imu_accel, "imu_accel", validate.MAX_ABS_ACCEL, 3),
                       "finite")
    if not bad.passed or not at_rest:
        return bad
    mean = float(np.mean([np.linalg.norm(m.imu_accel) for m in msgs]))
    ok = abs(mean - GRAVITY) <= limits.accel_tolerance
    return Check("accelerometer", ok, f"mean |f| = {mean:.2f} m/s^2 (at rest: {GRAVITY} ± {limits.accel_tolerance:g})")


def utime_check(msgs: Sequence) -> Check:
    utimes = np.array([m.utime for m in msgs], dtype=np.int64)
    steps = np.diff(utimes)
    if len(steps) and steps.min() <= 0:
        i = int(np.argmin(steps))
        return Check("utime", False, f"not increasing: {utimes[i]} then {utimes[i + 1]} (message {i + 1})")
    return Check("utime", True, "strictly increasing")


def check_robot_states(msgs: Sequence, names: Sequence[str], limits: Limits = Limits(),
                       arrival_s: Sequence[float] | None = None, at_rest: bool = True) -> list[Check]:
    """The bus-check checks on decoded ROBOT_STATEs; `arrival_s` None skips the rate check."""
    names = tuple(names)
    if not msgs:
        return [Check("received", False, "no (decodable) ROBOT_STATE")]
    checks = [Check("received", True, f"{len(msgs)} messages")]
    if arrival_s is not None:
        checks.append(rate_check([m.utime for m in msgs], arrival_s, limits))
    checks += [
        utime_check(msgs),
        _per_message("joint names", msgs, _names_problem(names), f"{len(names)} joints as in the model"),
        _per_message("joint values", msgs, _joint_values_problem, "finite, in range"),
        _per_message("imu orientation", msgs, _quat_problem(limits.quat_tolerance), "unit quaternions"),
        _per_message("gyro", msgs, lambda m: _bad_values(m.imu_gyro, "imu_gyro", validate.MAX_ABS_RATE, 3),
                     "finite, in range"),
        accel_check(msgs, limits, at_rest),
        _per_message("foot wrenches", msgs, _wrench_problem, "finite, in range"),
    ]
    return checks


def failed(checks: Sequence[Check]) -> list[str]:
    return [c.name for c in checks if not c.passed]


def format_report(checks: Sequence[Check], header: str) -> str:
    lines = [header] + [f"  {'PASS' if c.passed else 'FAIL'}  {c.name:<16} {c.detail}" for c in checks]
    bad = failed(checks)
    lines.append(f"FAIL: {', '.join(bad)}" if bad else "PASS: all checks passed")
    return "\n".join(lines)


# --- listening ---------------------------------------------------------------------------------

def collect(url: str, duration_s: float) -> tuple[list[float], list[bytes]]:
    """Raw ROBOT_STATE payloads with their arrival times [s, perf_counter] for duration_s of wall
    time; raises NoRobotState if none arrived."""
    lc = lcm.LCM(url)
    arrivals: list[float] = []
    payloads: list[bytes] = []

    def on_message(_channel: str, data: bytes) -> None:
        arrivals.append(time.perf_counter())
        payloads.append(data)

    lc.subscribe(channels.ROBOT_STATE, on_message).set_queue_capacity(100_000)
    deadline = time.perf_counter() + duration_s
    while (remaining := deadline - time.perf_counter()) > 0:
        if select.select([lc.fileno()], [], [], remaining)[0]:
            lc.handle()
    if not payloads:
        raise NoRobotState(f"no ROBOT_STATE on {url} within {duration_s:g} s")
    return arrivals, payloads


def decode_all(payloads: list[bytes]) -> tuple[list, Check]:
    msgs, errors = [], []
    for data in payloads:
        try:
            msgs.append(lcmtypes.robot_state_t.decode(data))
        except Exception as exc:  # noqa: BLE001 - any decode failure is a bad message
            errors.append(f"{type(exc).__name__}: {exc}")
    detail = f"{len(errors)} of {len(payloads)} undecodable ({errors[0][:80]})" if errors else "all decode"
    return msgs, Check("decoded", not errors, detail)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_common(parser)
    parser.add_argument("--duration", type=float, default=2.0, help="s of wall time to listen (default 2)")
    parser.add_argument("--rate-hz", type=float, default=Limits.rate_hz, help="expected ROBOT_STATE rate")
    parser.add_argument("--rate-tolerance", type=float, default=Limits.rate_tolerance,
                        help="allowed relative rate error (default 0.1)")
    parser.add_argument("--accel-tolerance", type=float, default=Limits.accel_tolerance,
                        help="m/s^2, allowed | mean |accel| - g | at rest (default 1.0)")


def main(args: argparse.Namespace) -> int:
    from quickster_hil.config import ConfigError
    from quickster_hil.robot import load_robot

    try:
        robot = load_robot(args.model).config
    except ConfigError as exc:
        print(f"bus-check: {exc}", file=sys.stderr)
        return 2
    if not (args.duration > 0 and args.rate_hz > 0):
        print("bus-check: --duration and --rate-hz must be > 0", file=sys.stderr)
        return 2
    header = (f"bus-check on {args.lcm_url}: {args.duration:g} s of ROBOT_STATE against "
              f"{robot.name} ({len(robot.joint_names)} joints)")
    try:
        arrivals, payloads = collect(args.lcm_url, args.duration)
    except NoRobotState as exc:
        print(format_report([Check("received", False, str(exc))], header))
        return 1
    msgs, decoded = decode_all(payloads)
    limits = Limits(rate_hz=args.rate_hz, rate_tolerance=args.rate_tolerance, accel_tolerance=args.accel_tolerance)
    checks = check_robot_states(msgs, robot.joint_names, limits, None)
    checks.insert(1, decoded)
    checks.insert(2, rate_check([m.utime for m in msgs], arrivals, limits))  # all arrivals: a bad one still arrived
    print(format_report(checks, header))
    return 1 if failed(checks) else 0
