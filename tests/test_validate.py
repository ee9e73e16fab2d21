"""quickster_hil/validate.py: which messages are accepted, and the reason given for each rejection,
on good and bad STATE_ESTIMATE, SIM_TRUTH, ROBOT_STATE and JOINT_COMMAND messages."""

from __future__ import annotations

import math

import numpy as np
import pytest

import lcmtypes
from quickster_hil import validate
from quickster_hil.bus import MessageRejected
from quickster_hil.robot import load_robot

NAMES = load_robot().config.joint_names
N = len(NAMES)
PI4 = 4 * math.pi


def verdict(check, msg) -> str | None:
    """None if check accepts msg, else the reason it gives."""
    try:
        check(msg)
    except MessageRejected as exc:
        return str(exc)
    return None


def base_fields(msg, rng) -> None:
    q = rng.normal(size=4)
    msg.base_position_in_world, msg.base_quat_wxyz = [0.1, -0.2, 0.8], (q / np.linalg.norm(q)).tolist()
    msg.base_velocity_in_world, msg.base_angular_velocity_in_base = [0.7, 0.0, 0.01], [0.1, -0.2, 0.3]
    msg.num_joints, msg.joint_name = N, list(NAMES)
    msg.q, msg.qd = rng.uniform(-3, 3, N).tolist(), rng.uniform(-20, 20, N).tolist()
    msg.foot_contact, msg.foot_position_in_world = [True, False], [[0.0, 0.1, 0.0], [0.1, -0.1, 0.05]]


def good_estimate(rng) -> lcmtypes.state_estimate_t:
    msg = lcmtypes.state_estimate_t()
    msg.utime, msg.valid, msg.status = 1_234_000, True, "ok"
    base_fields(msg, rng)
    msg.contact_probability = [1.0, 0.0]
    msg.num_states, msg.state_name = 12, [f"x{i}" for i in range(12)]
    msg.covariance_diagonal = rng.uniform(0, 1e-2, 12).tolist()
    msg.num_innovations, msg.innovation = 12, rng.normal(size=12).tolist()
    return lcmtypes.state_estimate_t.decode(msg.encode())  # as the bus hands it over: tuples


def good_truth(rng) -> lcmtypes.sim_truth_t:
    msg = lcmtypes.sim_truth_t()
    msg.utime = 5_000
    base_fields(msg, rng)
    msg.com_position_in_world, msg.com_velocity_in_world = [0.0, 0.0, 0.7], [0.5, 0.0, 0.0]
    return lcmtypes.sim_truth_t.decode(msg.encode())


def with_value(field: str, index, value):
    """A change that sets msg.<field>[index] (index None: the whole field, a tuple: nested)."""
    def change(msg):
        if index is None:
            setattr(msg, field, value)
            return
        rows = [list(r) if isinstance(r, (list, tuple)) else r for r in getattr(msg, field)]
        if isinstance(index, tuple):
            rows[index[0]][index[1]] = value
        else:
            rows[index] = value
        setattr(msg, field, rows)
    return change


def both(*changes):
    def change(msg):
        for c in changes:
            c(msg)
    return change


FLOATING_BASE_CASES = [
    ("good", lambda m: None, None),
    ("utime negative", with_value("utime", None, -1), "utime = -1 outside [0, 315360000000000] us"),
    ("utime too large", with_value("utime", None, 10 ** 18),
     "utime = 1000000000000000000 outside [0, 315360000000000] us"),
    ("a joint too few", both(with_value("num_joints", None, N - 1), with_value("joint_name", None, list(NAMES[:-1]))),
     f"num_joints = {N - 1}, model has {N}"),
    ("joints swapped", with_value("joint_name", None, [NAMES[1], NAMES[0], *NAMES[2:]]),
     f"joint names differ from the model: {NAMES[1]!r} where {NAMES[0]!r} expected"),
    ("q too short", with_value("q", None, [0.0] * (N - 1)), f"q has {N - 1} entries, expected {N}"),
    ("qd too long", with_value("qd", None, [0.0] * (N + 1)), f"qd has {N + 1} entries, expected {N}"),
    ("q NaN", with_value("q", 3, math.nan), "q is not finite"),
    ("q at the limit", with_value("q", 0, -PI4), None),
    ("q just over", with_value("q", 0, PI4 * (1 + 1e-15)), "q = 12.5664 out of range (|x| <= 12.5664)"),
    ("qd -inf", with_value("qd", N - 1, -math.inf), "qd is not finite"),
    ("qd out of range", with_value("qd", 2, 101.0), "qd = 101 out of range (|x| <= 100)"),
    ("q and qd bad: q named", both(with_value("qd", 0, math.nan), with_value("q", 1, 1e3)),
     "q = 1000 out of range (|x| <= 12.5664)"),
    ("base position inf", with_value("base_position_in_world", 2, math.inf), "base_position_in_world is not finite"),
    ("base velocity out of range", with_value("base_velocity_in_world", 0, -50.5),
     "base_velocity_in_world = -50.5 out of range (|x| <= 50)"),
    ("angular velocity NaN", with_value("base_angular_velocity_in_base", 1, math.nan),
     "base_angular_velocity_in_base is not finite"),
    ("foot position out of range", with_value("foot_position_in_world", (1, 2), 1e5),
     "foot_position_in_world = 100000 out of range (|x| <= 10000)"),
    ("foot position NaN", with_value("foot_position_in_world", (0, 0), math.nan),
     "foot_position_in_world is not finite"),
    ("huge values overflowing a sum", with_value("q", None, [1.7e308] * N),
     "q = 1.7e+308 out of range (|x| <= 12.5664)"),
    ("negative zero", with_value("q", 0, -0.0), None),
    ("quaternion not unit", with_value("base_quat_wxyz", None, [1.02, 0.0, 0.0, 0.0]),
     "base_quat_wxyz has norm 1.0200, not a unit quaternion"),
    ("quaternion almost unit", with_value("base_quat_wxyz", None, [0.0, 0.0, 0.0, 1.0099]), None),
    ("quaternion zero", with_value("base_quat_wxyz", None, [0.0] * 4),
     "base_quat_wxyz has norm 0.0000, not a unit quaternion"),
    ("quaternion NaN", with_value("base_quat_wxyz", 2, math.nan), "base_quat_wxyz is not 4 finite numbers"),
    ("quaternion inf", with_value("base_quat_wxyz", None, [math.inf, 0.0, 0.0, 0.0]),
     "base_quat_wxyz is not 4 finite numbers"),
    ("quaternion huge", with_value("base_quat_wxyz", None, [1e200, 0.0, 0.0, 0.0]),
     "base_quat_wxyz has norm inf, not a unit quaternion"),
    ("quaternion of 3", with_value("base_quat_wxyz", None, [1.0, 0.0, 0.0]), "base_quat_wxyz is not 4 finite numbers"),
]
ESTIMATE_CASES = [
    ("contact probability over 1", with_value("contact_probability", 0, 1.5),
     "contact_probability = 1.5 out of range (|x| <= 1)"),
    ("covariance too large", with_value("covariance_diagonal", 11, 1e13),
     "covariance_diagonal = 1e+13 out of range (|x| <= 1e+12)"),
    ("covariance NaN", with_value("covariance_diagonal", 0, math.nan), "covariance_diagonal is not finite"),
    ("covariance size", with_value("covariance_diagonal", None, [0.0] * 11),
     "covariance_diagonal/state_name sizes differ from num_states"),
    ("state names size", with_value("state_name", None, ["a"]),
     "covariance_diagonal/state_name sizes differ from num_states"),
    ("no filter states", both(with_value("num_states", None, 0), with_value("state_name", None, []),
                              with_value("covariance_diagonal", None, [])), None),
    ("innovation size", with_value("innovation", None, [0.0]), "innovation size differs from num_innovations"),
    ("innovation NaN (not checked)", with_value("innovation", 0, math.nan), None),
    ("invalid estimate (still well formed)",
     both(with_value("valid", None, False), with_value("status", None, "stale")), None),
]
TRUTH_CASES = [
    ("CoM position NaN", with_value("com_position_in_world", 1, math.nan), "com_position_in_world is not finite"),
    ("CoM velocity out of range", with_value("com_velocity_in_world", 2, 60.0),
     "com_velocity_in_world = 60 out of range (|x| <= 50)"),
]


MESSAGES = {"state_estimate": (good_estimate, validate.make_state_estimate),
            "sim_truth": (good_truth, validate.make_sim_truth)}
CASES = [("state_estimate", *case) for case in FLOATING_BASE_CASES + ESTIMATE_CASES] + \
        [("sim_truth", *case) for case in FLOATING_BASE_CASES + TRUTH_CASES]


@pytest.mark.parametrize("kind, label, change, reason", CASES, ids=[f"{c[0]}: {c[1]}" for c in CASES])
def test_floating_base_verdicts(kind, label, change, reason):
    good, make_validator = MESSAGES[kind]
    msg = good(np.random.default_rng(0))
    change(msg)
    assert verdict(make_validator(NAMES), msg) == reason


def reference_numbers(fields, nested, msg) -> None:
    """Each field in turn through validate.finite: the readable check NumericFields must equal."""
    for name, limit in fields:
        values = getattr(msg, name)
        validate.finite(validate.flat(values) if name in nested else values, name, limit)


def reference_unit_quaternion(quat_wxyz, what: str) -> None:
    if len(quat_wxyz) != 4 or not all(math.isfinite(x) for x in quat_wxyz):
        raise MessageRejected(f"{what} is not 4 finite numbers")
    norm = math.sqrt(sum(x * x for x in quat_wxyz))
    if abs(norm - 1.0) > 1e-2:
        raise MessageRejected(f"{what} has norm {norm:.4f}, not a unit quaternion")


BAD = (math.nan, -math.inf, math.inf, 1e300, -1e13, 1e5, 101.0, -51.0, 13.0, 1.5, 1.7e308)


def corrupted_estimate(rng) -> lcmtypes.state_estimate_t:
    """A good estimate with a few random entries of its numeric fields replaced by bad values."""
    msg = good_estimate(rng)
    fields = [name for name, _ in validate.FLOATING_BASE] + ["contact_probability", "covariance_diagonal"]
    for _ in range(rng.integers(0, 4)):
        name = str(rng.choice(fields))
        value = getattr(msg, name)
        row = int(rng.integers(len(value)))
        if name == "foot_position_in_world":
            with_value(name, (row, int(rng.integers(3))), BAD[rng.integers(len(BAD))])(msg)
        else:
            with_value(name, row, BAD[rng.integers(len(BAD))])(msg)
    return msg


def test_numeric_fields_decide_and_explain_as_the_field_by_field_check():
    fields = validate.FLOATING_BASE + [("contact_probability", 1.0), ("covariance_diagonal", 1e12)]
    nested = ("foot_position_in_world",)
    numbers, rng = validate.NumericFields(fields, nested), np.random.default_rng(1)
    verdicts = set()
    for _ in range(2000):
        msg = corrupted_estimate(rng)
        expected = verdict(lambda m: reference_numbers(fields, nested, m), msg)
        assert verdict(numbers.check, msg) == expected
        verdicts.add(expected)
    assert None in verdicts and len(verdicts) > 30  # both outcomes, and many different reasons


def test_unit_quaternion_decides_and_explains_as_the_readable_check():
    rng = np.random.default_rng(2)
    specials = (math.nan, math.inf, -math.inf, 0.0, 1e200, -1e-200)
    for k in range(5000):
        q = rng.normal(size=4)
        q *= (1.0 + rng.choice([-1, 1]) * rng.uniform(0.009, 0.011)) / np.linalg.norm(q)  # near the limit
        quat = q.tolist()
        if k % 5 == 0:
            quat[rng.integers(4)] = specials[rng.integers(len(specials))]
        if k % 11 == 0:
            quat = quat[:int(rng.integers(0, 6))] + [0.0] * int(k % 2)
        expected = verdict(lambda m: reference_unit_quaternion(m, "q"), quat)
        assert verdict(lambda m: validate.unit_quaternion(m, "q"), quat) == expected


def robot_state(rng) -> lcmtypes.robot_state_t:
    msg = lcmtypes.robot_state_t()
    msg.utime, msg.num_joints, msg.joint_name = 1000, N, list(NAMES)
    msg.q, msg.qd, msg.tau_measured = [0.1] * N, [0.0] * N, rng.uniform(-50, 50, N).tolist()
    msg.imu_quat_wxyz, msg.imu_gyro, msg.imu_accel = [1.0, 0.0, 0.0, 0.0], [0.0] * 3, [0.0, 0.0, 9.81]
    msg.wrench_left_in_sole = msg.wrench_right_in_sole = [0.0, 0.0, 200.0, 0.0, 0.0, 0.0]
    return lcmtypes.robot_state_t.decode(msg.encode())


def joint_command(rng) -> lcmtypes.joint_command_t:
    msg = lcmtypes.joint_command_t()
    msg.num_joints, msg.joint_name = N, list(NAMES)
    msg.tau_ff, msg.q_des, msg.qd_des = rng.uniform(-50, 50, N).tolist(), [0.0] * N, [0.0] * N
    msg.kp, msg.kd = [100.0] * N, [2.0] * N
    return lcmtypes.joint_command_t.decode(msg.encode())


@pytest.mark.parametrize("make, change, reason", [
    (robot_state, lambda m: None, None),
    (robot_state, with_value("imu_accel", 2, math.nan), "imu_accel is not finite"),
    (robot_state, with_value("tau_measured", 0, 6000.0), "tau_measured = 6000 out of range (|x| <= 5000)"),
    (robot_state, with_value("wrench_left_in_sole", 2, -2e5),
     "wrench_left_in_sole = -200000 out of range (|x| <= 100000)"),
    (robot_state, with_value("imu_quat_wxyz", None, [0.9, 0.0, 0.0, 0.0]),
     "imu_quat_wxyz has norm 0.9000, not a unit quaternion"),
    (joint_command, lambda m: None, None),
    (joint_command, with_value("mode", None, 5), "mode = 5 is not MODE_TORQUE or MODE_DAMPING"),
    (joint_command, with_value("kd", 4, math.inf), "kd is not finite"),
    (joint_command, with_value("kp", 0, -1.0), "negative PD gain"),
    (joint_command, with_value("q_des", 1, 20.0), "q_des = 20 out of range (|x| <= 12.5664)"),
])
def test_robot_state_and_joint_command_verdicts(make, change, reason):
    msg = make(np.random.default_rng(3))
    change(msg)
    check = validate.make_robot_state(NAMES) if make is robot_state else validate.make_joint_command(NAMES)
    assert verdict(check, msg) == reason


def test_joint_limits_refuse_what_no_joint_can_report():
    from quickster_hil.model import load_model
    from quickster_hil.validate import JointLimits

    robot = load_model()
    limits = JointLimits.of(robot)
    q, qd = robot.nominal_joint_positions(), np.zeros(robot.num_joints)
    limits.check(q, qd, "joint")  # the nominal posture at rest
    knee = robot.joint_names.index("left_knee")
    for bad_q, bad_qd, why in ((limits.upper[knee] + 0.25, 0.0, "beyond its range"),
                               (q[knee], 3.1 * limits.velocity[knee], "beyond 3 x its limit")):
        q2, qd2 = q.copy(), qd.copy()
        q2[knee], qd2[knee] = bad_q, bad_qd
        with pytest.raises(MessageRejected, match=why):
            limits.check(q2, qd2, "joint")

    class State:
        def __init__(self, utime, q):
            self.utime, self.q = utime, q
    before = State(1_000_000, q)
    moved = q.copy()
    moved[knee] += 2.9 * limits.velocity[knee] * 0.001  # within 3 x v_max over 1 ms
    assert limits.jump(before, State(1_001_000, moved)) == ""
    moved[knee] = q[knee] + 3.0 * limits.velocity[knee] * 0.001 + 0.06  # a glitch
    assert limits.jump(before, State(1_001_000, moved)).startswith(f"q[{knee}] jumped")
    assert limits.jump(before, State(1_100_000, moved)) == ""  # possible after 100 ms
