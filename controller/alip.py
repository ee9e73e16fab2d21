"""ALIP step placement (paper §Background and §Step Placement Control).

Symbols as in the paper (docs/notation.md): x, y CoM minus pendulum base [m]; L_x, L_y angular
momentum about the pendulum base [kg m²/s]; m mass [kg]; Δz = dz pendulum height [m];
ω = omega = √(g/Δz) [1/s]; T step time [s]; λ = lam closed-loop pole; μ = mu step width [m].

Units departure: the paper's Eq. (pole-placement) writes k_p = (c − λ)/(m Δz ω s), but its
Eq. (closed-loop-alip) only has eigenvalue λ if k_p is in seconds; we use
k_p = (cosh ωT − λ)/(ω sinh ωT) [s] (the paper's k_p times m Δz), as the tests check.
"""

from __future__ import annotations

import math

import numpy as np

GRAVITY = 9.81  # m/s²


def omega_of(dz: float, g: float = GRAVITY) -> float:
    """ω = √(g/Δz) [1/s]  (Eq. lip_dynamics)."""
    return math.sqrt(g / dz)


def step_to_step_matrix(omega: float, m: float, dz: float, dT: float) -> np.ndarray:
    """Eq. (alip_step_to_step): [x(T); L(T)] = A(ΔT) [x(t); L(t)], ΔT = T − t.

    A = [[c, s/(m Δz ω)], [m Δz ω s, c]], c = cosh(ωΔT), s = sinh(ωΔT).
    """
    c, s = math.cosh(omega * dT), math.sinh(omega * dT)
    return np.array([[c, s / (m * dz * omega)], [m * dz * omega * s, c]])


def predict(x: float, L: float, omega: float, m: float, dz: float, dT: float) -> tuple[float, float]:
    """(x(T), L(T)) from (x(t), L(t)) by Eq. (alip_step_to_step)."""
    c, s = math.cosh(omega * dT), math.sinh(omega * dT)
    return c * x + s / (m * dz * omega) * L, m * dz * omega * s * x + c * L


def touchdown_gain(omega: float, T: float, lam: float) -> float:
    """Eq. (pole-placement) in seconds: k_p = (cosh ωT − λ)/(ω sinh ωT)  [s]."""
    return (math.cosh(omega * T) - lam) / (omega * math.sinh(omega * T))


def closed_loop_matrix(omega: float, m: float, dz: float, T: float, k_p: float) -> np.ndarray:
    """Eq. (closed-loop-alip): [x; L]_{k+1} = A_cl [x; L]_k with k_p in seconds.

    A_cl = [[−k_p ω s, −k_p c/(m Δz)], [m Δz ω s, c]] (c, s at ωT); eigenvalues {0, c − k_p ω s}.
    """
    c, s = math.cosh(omega * T), math.sinh(omega * T)
    return np.array([[-k_p * omega * s, -k_p * c / (m * dz)], [m * dz * omega * s, c]])


def step_width_offset_paper(mu: float, omega: float, T: float) -> float:
    """Eq. (step-offset): Δξ_sw = μ / (1 + e^{ωT})  [m]."""
    return mu / (1.0 + math.exp(omega * T))


def speed_offset_paper(v_d: float, omega: float, T: float) -> float:
    """Eq. (step-offset): Δξ_sp(v_d) = −v_d T / (e^{ωT} − 1)  [m]."""
    return -v_d * T / (math.exp(omega * T) - 1.0)


def step_width_offset_exact(mu: float, omega: float, T: float, lam: float) -> float:
    """Width offset whose periodic orbit under Eq. (desired_step) has step width exactly μ.

    Symmetric lateral orbit: y₀ = ∓μ/2 with ẏ₀ = ±(μ/2) ω tanh(ωT/2); solving the placement
    law for the offset gives Δξ_sw = μ (1 + λ) / (2 (1 + cosh ωT))  [m]. The paper's
    μ/(1 + e^{ωT}) is the capture-point value; it makes steps ≈15 % wider here.
    """
    return mu * (1.0 + lam) / (2.0 * (1.0 + math.cosh(omega * T)))


def speed_offset_exact(v_d: float, omega: float, T: float, lam: float) -> float:
    """Speed offset whose periodic orbit has mean CoM velocity exactly v_d.

    Periodic orbit of the closed loop: mean velocity = 2 b (cosh ωT − 1) / ((1 − λ) T) for an
    offset x_{k+1} += b, hence Δξ_sp = −b = −v_d T (1 − λ) / (2 (cosh ωT − 1))  [m].
    (The paper's −v_d T/(e^{ωT} − 1) gives 2(cosh ωT − 1)/(e^{ωT} − 1) ≈ 0.84 v_d at λ = 0.)
    """
    return -v_d * T * (1.0 - lam) / (2.0 * (math.cosh(omega * T) - 1.0))


def desired_step(x_k: float, y_k: float, L_x_k: float, L_y_k: float, m: float, dz: float,
                 omega: float, T: float, k_p: float, d_xi_sp_x: float, d_xi_sp_y: float,
                 d_xi_sw: float) -> tuple[float, float]:
    """Eq. (desired_step): CoM relative to the next stance foot at the next step's start.

    x_{k+1} = −k_p ω x_k s − (k_p/(mΔz)) L_{y,k} c − Δξ_sp(ẋ_d)
    y_{k+1} = −k_p ω y_k s + (k_p/(mΔz)) L_{x,k} c − Δξ_sp(ẏ_d) − Δξ_sw
    with (x_k, y_k, L_x,k, L_y,k) at the start of step k and c, s at ωT. The sign of Δξ_sw
    alternates with the support side (pass ±Δξ_sw).
    """
    c, s = math.cosh(omega * T), math.sinh(omega * T)
    x_next = -k_p * omega * x_k * s - k_p / (m * dz) * L_y_k * c - d_xi_sp_x
    y_next = -k_p * omega * y_k * s + k_p / (m * dz) * L_x_k * c - d_xi_sp_y - d_xi_sw
    return x_next, y_next


def next_state_from_prediction(L_x_T: float, L_y_T: float, m: float, dz: float, k_p: float,
                               d_xi_sp_x: float, d_xi_sp_y: float, d_xi_sw: float) -> tuple[float, float]:
    """Eq. (step-placement-law) plus offsets, from the predicted end-of-step momentum.

    x_{k+1} = −k_p L_y(T)/(mΔz) − Δξ_sp(ẋ_d);  y_{k+1} = +k_p L_x(T)/(mΔz) − Δξ_sp(ẏ_d) − Δξ_sw.
    Evaluated at the start of the step this is exactly Eq. (desired_step); evaluated every tick
    with L(T) predicted from the current state it is the re-planning that recovers from pushes.
    """
    x_next = -k_p * L_y_T / (m * dz) - d_xi_sp_x
    y_next = k_p * L_x_T / (m * dz) - d_xi_sp_y - d_xi_sw
    return x_next, y_next


def alip_state(p_com: np.ndarray, v_com: np.ndarray, k_com: np.ndarray, p_base: np.ndarray,
               m: float) -> tuple[np.ndarray, np.ndarray]:
    """(r, L): CoM minus pendulum base and angular momentum about the base, same axes as inputs.

    L = (c − p) × m v_c + k_c, k_c the centroidal angular momentum (Pinocchio's h_g angular).
    """
    r = p_com - p_base
    v = m * v_com
    L = np.array([r[1] * v[2] - r[2] * v[1], r[2] * v[0] - r[0] * v[2], r[0] * v[1] - r[1] * v[0]])
    return r, L + k_com
