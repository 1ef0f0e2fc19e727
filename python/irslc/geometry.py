"""The array geometry in one place (docs/model.md §2–§3): subcarrier frequencies, the ULA's
wavenumbers and steering vectors, and the maps between the world frame and the array frame.

Positions are in the world frame (m). The array frame has its origin at ``Q_BS``, its x axis
``e_x`` along the ULA (``Scenario.axis``) and its y axis ``e_y`` the axis turned by +90°
(``Scenario.normal``); angles are measured from ``e_x`` (rad), and the scene lies where
(Q − Q_BS)·e_y > 0.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from irslc.scenario import Scenario

__all__ = [
    "aoa_of",
    "array_depth",
    "array_polar",
    "steering",
    "subcarrier_frequencies",
    "to_world",
    "wavenumbers",
]


def subcarrier_frequencies(scenario: Scenario, n: int | None = None) -> np.ndarray:
    """Baseband f_n = n Δf for n = 1..n (default N_c), eq. (2), in Hz; shape (n,)."""
    n = scenario.n_sense_subcarriers if n is None else n
    return np.arange(1, n + 1) * scenario.subcarrier_spacing_hz


def wavenumbers(scenario: Scenario, freqs: np.ndarray) -> np.ndarray:
    """κ_n = 2π (f_c + f_n) d_A / c (rad per element), the phase step of a_n (docs/model.md §3)."""
    s = scenario
    return 2 * np.pi * (s.carrier_hz + freqs) * s.element_spacing_m / s.speed_of_light_mps


def steering(scenario: Scenario, n_elements: int, angle: Any, freqs: np.ndarray) -> np.ndarray:
    """ULA steering vectors a_n(angle)[t] = e^{−j κ_n t cos(angle)}, eqs. (3)–(4) with the 1/c
    of docs/model.md §3: complex shape (len(freqs), n_elements)."""
    kappa = wavenumbers(scenario, freqs)
    t = np.arange(n_elements)
    a: np.ndarray = np.exp(-1j * kappa[:, None] * t[None, :] * np.cos(angle))
    return a


def to_world(scenario: Scenario, distance: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """World positions (..., 2) (m) of the array-frame polar coordinates (distance (m), angle
    (rad from e_x)): Q = Q_BS + d (cos θ e_x + sin θ e_y)."""
    ex, ey = np.array(scenario.axis), np.array(scenario.normal)
    q0 = np.array(scenario.bs_position_m)
    d, a = distance, angle
    q: np.ndarray = q0 + d[..., None] * (np.cos(a)[..., None] * ex + np.sin(a)[..., None] * ey)
    return q


def array_polar(scenario: Scenario, position: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The inverse of :func:`to_world` in front of the array: (‖Q − Q_BS‖ (m),
    arccos((Q − Q_BS)·e_x / ‖Q − Q_BS‖) (rad)) for (..., 2) world positions (docs/model.md §2)."""
    r = np.asarray(position) - np.array(scenario.bs_position_m)
    d = np.linalg.norm(r, axis=-1)
    return d, np.arccos(np.clip((r @ np.array(scenario.axis)) / d, -1.0, 1.0))


def aoa_of(scenario: Scenario, position: np.ndarray) -> np.ndarray:
    """Eq. (37): θ̂_0 = arccos((Q̂ − Q_BS)ᵀ e_x / ‖Q̂ − Q_BS‖) (rad), for (..., 2) positions."""
    return array_polar(scenario, position)[1]


def array_depth(scenario: Scenario, position: np.ndarray) -> np.ndarray:
    """(Q − Q_BS)·e_y (m) for (..., 2) positions: > 0 in front of the array (docs/model.md §2)."""
    depth: np.ndarray = (np.asarray(position) - np.array(scenario.bs_position_m)) @ np.array(
        scenario.normal
    )
    return depth
