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
    """Baseband subcarrier frequencies f_n = n Δf for n = 1..n, eq. (2).

    Parameters
    ----------
    scenario : Scenario
        Supplies the subcarrier spacing Δf (Hz) and the default count N_c.
    n : int or None, optional
        The number of subcarriers; None (the default) takes ``scenario.n_sense_subcarriers``
        (N_c).

    Returns
    -------
    numpy.ndarray
        f_n (Hz), float shape (n,), f_1 = Δf, …, f_n = n Δf.
    """
    n = scenario.n_sense_subcarriers if n is None else n
    return np.arange(1, n + 1) * scenario.subcarrier_spacing_hz


def wavenumbers(scenario: Scenario, freqs: np.ndarray) -> np.ndarray:
    """The ULA wavenumbers κ_n = 2π (f_c + f_n) d_A / c, the phase step of a_n (docs/model.md §3).

    Parameters
    ----------
    scenario : Scenario
        Supplies the carrier f_c (Hz), the element spacing d_A (m) and the speed of light c
        (m/s).
    freqs : numpy.ndarray
        Baseband frequencies f_n (Hz), any shape, e.g. from :func:`subcarrier_frequencies`.

    Returns
    -------
    numpy.ndarray
        κ_n (rad per element), float, the shape of `freqs`.
    """
    s = scenario
    out: np.ndarray = (
        2 * np.pi * (s.carrier_hz + freqs) * s.element_spacing_m / s.speed_of_light_mps
    )
    return out


def steering(scenario: Scenario, n_elements: int, angle: Any, freqs: np.ndarray) -> np.ndarray:
    """ULA steering vectors a_n(angle)[t] = e^{−j κ_n t cos(angle)}, eqs. (3)–(4).

    The phase step κ_n carries the 1/c of docs/model.md §3 (:func:`wavenumbers`).

    Parameters
    ----------
    scenario : Scenario
        Supplies the array constants of :func:`wavenumbers`.
    n_elements : int
        The number of array elements (N_T or N_R); the element index is t = 0..n_elements − 1.
    angle : float
        The angle (rad) measured from the array axis e_x.
    freqs : numpy.ndarray
        Baseband frequencies f_n (Hz), shape (n,).

    Returns
    -------
    numpy.ndarray
        a_n(angle), complex shape (len(freqs), n_elements), unit-modulus entries.
    """
    kappa = wavenumbers(scenario, freqs)
    t = np.arange(n_elements)
    a: np.ndarray = np.exp(-1j * kappa[:, None] * t[None, :] * np.cos(angle))
    return a


def to_world(scenario: Scenario, distance: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """World positions Q = Q_BS + d (cos θ e_x + sin θ e_y) of array-frame polar coordinates.

    The array frame is that of the module docstring (docs/model.md §2).

    Parameters
    ----------
    scenario : Scenario
        Supplies Q_BS (``bs_position_m``), e_x (``axis``) and e_y (``normal``).
    distance : numpy.ndarray
        d = ‖Q − Q_BS‖ (m), shape (...).
    angle : numpy.ndarray
        θ (rad) from e_x, broadcastable with `distance`.

    Returns
    -------
    numpy.ndarray
        World positions Q (m), float shape (..., 2).
    """
    ex, ey = np.array(scenario.axis), np.array(scenario.normal)
    q0 = np.array(scenario.bs_position_m)
    d, a = distance, angle
    q: np.ndarray = q0 + d[..., None] * (np.cos(a)[..., None] * ex + np.sin(a)[..., None] * ey)
    return q


def array_polar(scenario: Scenario, position: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The inverse of :func:`to_world` in front of the array (docs/model.md §2).

    Parameters
    ----------
    scenario : Scenario
        Supplies Q_BS (``bs_position_m``) and e_x (``axis``).
    position : numpy.ndarray
        World positions Q (m), shape (..., 2).

    Returns
    -------
    distance : numpy.ndarray
        ‖Q − Q_BS‖ (m), shape (...).
    angle : numpy.ndarray
        arccos((Q − Q_BS)·e_x / ‖Q − Q_BS‖) (rad) in [0, π], shape (...); a position behind
        the array (negative :func:`array_depth`) maps to its mirror image in front.
    """
    r = np.asarray(position) - np.array(scenario.bs_position_m)
    d = np.linalg.norm(r, axis=-1)
    return d, np.arccos(np.clip((r @ np.array(scenario.axis)) / d, -1.0, 1.0))


def aoa_of(scenario: Scenario, position: np.ndarray) -> np.ndarray:
    """The angle of arrival of eq. (37), θ̂_0 = arccos((Q̂ − Q_BS)ᵀ e_x / ‖Q̂ − Q_BS‖).

    Parameters
    ----------
    scenario : Scenario
        Supplies Q_BS (``bs_position_m``) and e_x (``axis``).
    position : numpy.ndarray
        World positions Q̂ (m), shape (..., 2).

    Returns
    -------
    numpy.ndarray
        θ̂_0 (rad) in [0, π], shape (...): the angle of :func:`array_polar`.
    """
    return array_polar(scenario, position)[1]


def array_depth(scenario: Scenario, position: np.ndarray) -> np.ndarray:
    """The depth (Q − Q_BS)·e_y in front of the array (docs/model.md §2).

    Parameters
    ----------
    scenario : Scenario
        Supplies Q_BS (``bs_position_m``) and e_y (``normal``).
    position : numpy.ndarray
        World positions Q (m), shape (..., 2).

    Returns
    -------
    numpy.ndarray
        (Q − Q_BS)·e_y (m), shape (...): > 0 in front of the array, where the scene lies.
    """
    depth: np.ndarray = (np.asarray(position) - np.array(scenario.bs_position_m)) @ np.array(
        scenario.normal
    )
    return depth
