"""Rotations (quickster_hil/rotations.py) and the controller's state from a message: Pinocchio q, v
(quickster_hil.model.configuration/velocity, controller.state.from_message) against plain numpy."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import lcmtypes
from controller.state import from_message
from quickster_hil import model, rotations

TOLERANCE = 1e-15  # relative to max(1, |v|): a few roundings apart


def random_quaternions(rng, count: int) -> list[np.ndarray]:
    """Unit quaternions, and some of other norms (they are normalised where used)."""
    q = rng.normal(size=(count, 4))
    unit = q / np.linalg.norm(q, axis=1, keepdims=True)
    return [unit[k] if k % 3 else q[k] * 10.0 ** rng.uniform(-3, 3) for k in range(count)]


def rotate(quat_wxyz: np.ndarray, v: np.ndarray) -> np.ndarray:
    """q ⊗ (0, v) ⊗ q* with the unit quaternion of quat_wxyz."""
    q = quat_wxyz / np.linalg.norm(quat_wxyz)
    conjugate = q * np.array([1.0, -1.0, -1.0, -1.0])
    return rotations.quat_multiply_wxyz(rotations.quat_multiply_wxyz(q, np.concatenate([[0.0], v])), conjugate)[1:]


def test_the_matrix_rotates_as_the_quaternion_product():
    rng = np.random.default_rng(0)
    for quat in random_quaternions(rng, 2000):
        R, v = rotations.quat_wxyz_to_matrix(quat), rng.normal(size=3)
        assert R.shape == (3, 3) and R.dtype == float
        assert np.allclose(R @ R.T, np.eye(3), rtol=0, atol=1e-15 * 8)
        assert np.allclose(R @ v, rotate(quat, v), rtol=0, atol=1e-15 * 8 * np.linalg.norm(v))
        assert np.array_equal(rotations.quat_wxyz_to_matrix(quat.tolist()), R)


def test_a_world_vector_in_the_body_is_the_transposed_matrix_times_it():
    rng = np.random.default_rng(1)
    for quat in random_quaternions(rng, 5000):
        v_in_world = rng.normal(size=3) * 10.0 ** rng.uniform(-3, 2)
        expected = rotations.quat_wxyz_to_matrix(quat).T @ v_in_world
        got = rotations.world_vector_in_body(tuple(quat.tolist()), tuple(v_in_world.tolist()))
        assert isinstance(got, tuple) and len(got) == 3
        assert np.max(np.abs(np.array(got) - expected)) <= TOLERANCE * max(1.0, np.linalg.norm(v_in_world))


def test_a_zero_quaternion_gives_nan_not_an_exception():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        assert np.isnan(rotations.world_vector_in_body((0.0, 0.0, 0.0, 0.0), (1.0, 2.0, 3.0))).all()
        assert np.isnan(rotations.quat_wxyz_to_matrix([0, 0, 0, 0])).all()


@pytest.mark.parametrize("as_input", [tuple, np.array, list], ids=["tuple", "ndarray", "list"])
def test_configuration_and_velocity_in_the_pinocchio_layout(as_input):
    rng = np.random.default_rng(2)
    for quat in random_quaternions(rng, 500):
        p, v, omega = rng.normal(size=3), rng.normal(size=3) * 10, rng.normal(size=3)
        q_joints, qd_joints = rng.normal(size=29), rng.normal(size=29)
        q = model.configuration(as_input(p.tolist()), as_input(quat.tolist()), as_input(q_joints.tolist()))
        assert q.dtype == float and np.array_equal(q, np.concatenate([p, quat[1:], quat[:1], q_joints]))
        v_pin = model.velocity(as_input(quat.tolist()), as_input(v.tolist()), as_input(omega.tolist()),
                               as_input(qd_joints.tolist()))
        R_world_base = rotations.quat_wxyz_to_matrix(quat)
        expected = np.concatenate([R_world_base.T @ v, omega, qd_joints])
        assert v_pin.dtype == float and v_pin.shape == expected.shape
        assert np.max(np.abs(v_pin - expected)) <= TOLERANCE * max(1.0, np.linalg.norm(v))
        assert np.array_equal(v_pin[3:], expected[3:])


def test_the_state_of_a_decoded_estimate():
    rng = np.random.default_rng(3)
    msg = lcmtypes.state_estimate_t()
    quat = rng.normal(size=4)
    quat /= np.linalg.norm(quat)
    msg.utime, msg.valid = 1_234_567, False
    msg.base_position_in_world, msg.base_quat_wxyz = [0.1, 0.2, 0.8], quat.tolist()
    msg.base_velocity_in_world, msg.base_angular_velocity_in_base = [0.7, -0.1, 0.05], [0.1, 0.2, 0.3]
    msg.num_joints, msg.joint_name = 29, [f"j{i}" for i in range(29)]
    msg.q, msg.qd, msg.foot_contact = rng.normal(size=29).tolist(), rng.normal(size=29).tolist(), [False, True]
    state = from_message(lcmtypes.state_estimate_t.decode(msg.encode()), "estimate")
    assert (state.utime, state.valid, state.source, state.foot_contact) == \
        (1_234_567, False, "estimate", {"left": False, "right": True})
    assert np.array_equal(state.q, np.concatenate([msg.base_position_in_world, quat[1:], quat[:1], msg.q]))
    R_world_base = rotations.quat_wxyz_to_matrix(quat)
    v_base_in_base = R_world_base.T @ msg.base_velocity_in_world
    expected_v = np.concatenate([v_base_in_base, msg.base_angular_velocity_in_base, msg.qd])
    assert np.max(np.abs(state.v - expected_v)) <= TOLERANCE
