"""Rotation helpers in plain numpy. Quaternions are always stored `quat_wxyz`."""

from __future__ import annotations

import math

import numpy as np


def quat_wxyz_to_matrix(quat_wxyz) -> np.ndarray:
    """R_world_body from a unit quaternion [w, x, y, z] (normalised here)."""
    return np.array(_matrix_entries(*_normalised(quat_wxyz))).reshape(3, 3)


def world_vector_in_body(quat_wxyz, v_in_world) -> tuple[float, float, float]:
    """R_world_bodyᵀ v_in_world: a world-frame vector in body coordinates, in plain floats (fast
    for one vector; the quaternion [w, x, y, z] is normalised here)."""
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = _matrix_entries(*_normalised(quat_wxyz))
    vx, vy, vz = v_in_world
    return (r00 * vx + r10 * vy + r20 * vz, r01 * vx + r11 * vy + r21 * vz, r02 * vx + r12 * vy + r22 * vz)


def _normalised(quat_wxyz) -> list[float]:
    """quat_wxyz / |quat_wxyz| as plain floats (|q| as np.linalg.norm computes it: sqrt(q·q))."""
    q = np.asarray(quat_wxyz, dtype=float)
    return (q / math.sqrt(q.dot(q))).tolist()


def _matrix_entries(w: float, x: float, y: float, z: float) -> tuple[float, ...]:
    """The rotation matrix of the unit quaternion [w, x, y, z], row by row."""
    return (1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
            2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
            2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y))


def matrix_to_quat_wxyz(R: np.ndarray) -> np.ndarray:
    """Unit quaternion [w, x, y, z] with w >= 0 from a rotation matrix (Shepperd's method)."""
    R = np.asarray(R, dtype=float)
    trace = np.trace(R)
    if trace > 0:
        s = 2.0 * np.sqrt(1.0 + trace)
        q = [0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s]
    else:
        i = int(np.argmax(np.diag(R)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + R[i, i] - R[j, j] - R[k, k])
        q = [0.0] * 4
        q[0] = (R[k, j] - R[j, k]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (R[j, i] + R[i, j]) / s
        q[1 + k] = (R[k, i] + R[i, k]) / s
    q = np.array(q)
    return q if q[0] >= 0 else -q


def quat_wxyz_to_xyzw(quat_wxyz) -> np.ndarray:
    w, x, y, z = quat_wxyz
    return np.array([x, y, z, w], dtype=float)


def quat_xyzw_to_wxyz(quat_xyzw) -> np.ndarray:
    x, y, z, w = quat_xyzw
    return np.array([w, x, y, z], dtype=float)


def quat_multiply_wxyz(a, b) -> np.ndarray:
    """Hamilton product a ⊗ b, both [w, x, y, z]."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array([
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    ])


def quat_from_axis_angle_wxyz(axis, angle: float) -> np.ndarray:
    axis = np.asarray(axis, dtype=float)
    axis = axis / np.linalg.norm(axis)
    return np.concatenate([[np.cos(angle / 2)], np.sin(angle / 2) * axis])


def rotation_z(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def yaw_of(R: np.ndarray) -> float:
    """Heading angle of a rotation: the yaw of its x axis projected on the ground [rad]."""
    return math.atan2(R[1, 0], R[0, 0])


def skew(v) -> np.ndarray:
    x, y, z = v
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def log_so3(R: np.ndarray) -> np.ndarray:
    """Rotation vector θ·axis of R [rad] (the inverse of the exponential map)."""
    cos_theta = np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0)
    theta = np.arccos(cos_theta)
    w = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    if theta < 1e-6:
        return 0.5 * w
    if np.pi - theta < 1e-4:
        axis = np.sqrt(np.maximum((np.diag(R) + 1.0) / 2.0, 0.0))
        axis *= np.where(w >= 0, 1.0, -1.0)
        return theta * axis / np.linalg.norm(axis)
    return theta / (2.0 * np.sin(theta)) * w
