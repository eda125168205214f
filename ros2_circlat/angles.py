"""Angles and the paper's error measures (eqs. 2, 8, 9).

All angles are radians. ``yaw`` is wrapped to [-pi, pi); the grasp angle of a two-finger
gripper is pi-periodic (a grasp at a and at a + pi is the same grasp) and folded to
[-pi/2, pi/2).
"""
from __future__ import annotations

import math

import numpy as np

TWO_PI = 2.0 * math.pi


def shift_to_angle(r, R: int):
    """Eq. 2: alpha = 2 pi r / R (works for fractional r from sub-bin estimates)."""
    return TWO_PI * np.asarray(r, dtype=np.float64) / R


def wrap_pi(a):
    """Wrap to [-pi, pi)."""
    return (np.asarray(a, dtype=np.float64) + math.pi) % TWO_PI - math.pi


def fold_half_pi(a):
    """Fold a pi-periodic (grasp) angle to [-pi/2, pi/2)."""
    return (np.asarray(a, dtype=np.float64) + math.pi / 2) % math.pi - math.pi / 2


def e_2pi(alpha, alpha_hat):
    """Eq. 8: E_2pi = (atan2(sin(a - a^), cos(a - a^)) / pi)^2; 1 at a 180-degree error."""
    d = np.asarray(alpha, dtype=np.float64) - np.asarray(alpha_hat, dtype=np.float64)
    return (np.arctan2(np.sin(d), np.cos(d)) / math.pi) ** 2


def e_pi(alpha, alpha_hat):
    """Eq. 9: E_pi = sin^2(a - a^); blind to 180-degree flips, 1 at 90 degrees."""
    d = np.asarray(alpha, dtype=np.float64) - np.asarray(alpha_hat, dtype=np.float64)
    return np.sin(d) ** 2


def angle_error_summary(alpha, alpha_hat) -> dict[str, float]:
    """E_2pi, E_pi (means) and the robotics-facing numbers beyond the paper.

    ``flip_rate`` is the share of estimates closer to the truth plus pi than to the truth
    (a 180-degree confusion, harmless for a two-finger grasp).
    """
    alpha = np.asarray(alpha, dtype=np.float64)
    alpha_hat = np.asarray(alpha_hat, dtype=np.float64)
    err = np.abs(wrap_pi(alpha_hat - alpha))
    deg = np.degrees(err)
    n = int(err.size)
    if n == 0:
        nan = float("nan")
        return {"n": 0, "E_2pi": nan, "E_pi": nan, "median_deg": nan, "within_5": nan,
                "within_10": nan, "within_15": nan, "flip_rate": nan}
    return {
        "n": n,
        "E_2pi": float(e_2pi(alpha, alpha_hat).mean()),
        "E_pi": float(e_pi(alpha, alpha_hat).mean()),
        "median_deg": float(np.median(deg)),
        "within_5": float((deg <= 5.0).mean()),
        "within_10": float((deg <= 10.0).mean()),
        "within_15": float((deg <= 15.0).mean()),
        "flip_rate": float((err > math.pi / 2).mean()),
    }
