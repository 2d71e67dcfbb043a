"""How the measured motion is differentiated: the needed loads of Eqs. 4-5 come from a_I and dw/dt.

A differentiator smooths a uniformly sampled series and gives its first and second time
derivatives, and the kernel the model's loads must carry so that needed minus model is the
missing load at one bandwidth. Two are provided; pass either (or your own with the same
three methods) to ``residuals.kinematics``:

- ``SavitzkyGolay`` (default): local quadratic fits over 0.2 s (scipy.signal.savgol_filter). At
  the record's ends the polynomial of the last window is evaluated (``mode="interp"``), so the
  derivative at the last sample is the fit's there, not a step against a padded constant: no
  edge artefact (measured on hop trials at rest: the last 0.1 s within 1.6x of the 0.5 s
  before it; the former smoothing, padded with the end value, gave 4x and more).
- ``Gaussian``: the former Gaussian smoothing (sigma 20 ms) followed by central differences,
  its ends continued by the local quadratic. Its stop band is cleaner (flight-force noise
  about 2.5x lower than the Savitzky-Golay's side lobes let through), its ends noisier.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
from scipy.ndimage import gaussian_filter1d


class Differentiator(Protocol):
    """Smoothing and differentiation of series sampled every dt seconds along axis 0."""

    def smooth(self, y: np.ndarray, dt: float) -> np.ndarray:
        """The series at the needed loads' bandwidth (same unit as y)."""
        ...

    def derivative(self, y: np.ndarray, dt: float, order: int) -> np.ndarray:
        """The order-th time derivative of y (unit of y per s^order)."""
        ...

    def load_kernel(self, y: np.ndarray, dt: float) -> np.ndarray:
        """A load series (N, N m) carried through the kernel the needed loads carry."""
        ...


def _window(width_s: float, dt: float, order: int, n: int) -> int:
    w = int(round(width_s / dt)) | 1  # odd
    w = max(w, order + 2 + (order % 2 == 0))
    if w > n:
        w = n if n % 2 else n - 1
    return w


@dataclass(frozen=True)
class SavitzkyGolay:
    """Savitzky-Golay local polynomial fits (order over width_s seconds); polynomial ends, no padding."""

    width_s: float = 0.20
    order: int = 2

    def smooth(self, y: np.ndarray, dt: float) -> np.ndarray:
        """Local-fit value (unit of y)."""
        return self.derivative(y, dt, 0)

    def derivative(self, y: np.ndarray, dt: float, order: int) -> np.ndarray:
        """order-th derivative of the local fit (unit of y / s^order)."""
        y = np.asarray(y, dtype=float)
        n = y.shape[0]
        w = _window(self.width_s, dt, self.order, n)
        if w <= self.order:  # too short to fit: plain differences
            out = y.copy()
            for _ in range(order):
                out = np.gradient(out, dt, axis=0)
            return out
        # imported here: scipy.signal (with scipy.stats under it) is half a second of every command's start,
        # and most commands (compare, fit, hop) never differentiate
        from scipy.signal import savgol_filter

        return savgol_filter(y, w, self.order, deriv=order, delta=dt, axis=0, mode="interp")

    def load_kernel(self, y: np.ndarray, dt: float) -> np.ndarray:
        """The same local fit applied to the model's loads (one bandwidth on both sides)."""
        return self.smooth(y, dt)


def _poly_pad(y: np.ndarray, n: int, fit_n: int, order: int = 2) -> np.ndarray:
    """y extended by n samples at each end with the least-squares polynomial (order) of its first/last fit_n samples."""
    m = y.shape[0]
    fit_n = min(max(fit_n, order + 2), m)
    if n <= 0 or fit_n <= order:
        return y
    k = np.arange(fit_n, dtype=float)
    V = np.vander(k, order + 1)
    head_c, *_ = np.linalg.lstsq(V, y[:fit_n].reshape(fit_n, -1), rcond=None)
    tail_c, *_ = np.linalg.lstsq(V, y[-fit_n:].reshape(fit_n, -1), rcond=None)
    head = np.vander(np.arange(-n, 0, dtype=float), order + 1) @ head_c
    tail = np.vander(np.arange(fit_n, fit_n + n, dtype=float), order + 1) @ tail_c
    shape = (n,) + y.shape[1:]
    return np.concatenate([head.reshape(shape), y, tail.reshape(shape)], axis=0)


@dataclass(frozen=True)
class Gaussian:
    """Gaussian smoothing (sigma_s) then central differences; the ends continued by the local quadratic
    (least squares over end_fit_s, constant acceleration) instead of a padded constant."""

    sigma_s: float = 0.020
    end_fit_s: float = 0.10

    def _g(self, y: np.ndarray, dt: float) -> np.ndarray:
        y = np.asarray(y, dtype=float)
        s = self.sigma_s / dt
        pad = int(4 * s) + 2
        z = gaussian_filter1d(_poly_pad(y, pad, int(round(self.end_fit_s / dt))), s, axis=0, mode="nearest")
        return z[pad : pad + y.shape[0]] if z.shape[0] > y.shape[0] else z

    def smooth(self, y: np.ndarray, dt: float) -> np.ndarray:
        """Gaussian-smoothed series (unit of y)."""
        return self._g(y, dt)

    def derivative(self, y: np.ndarray, dt: float, order: int) -> np.ndarray:
        """Central differences of the smoothed series (unit of y / s^order)."""
        out = self._g(y, dt)
        for _ in range(order):
            out = np.gradient(out, dt, axis=0, edge_order=2)
        return out

    def load_kernel(self, y: np.ndarray, dt: float) -> np.ndarray:
        """Gaussian, then the [1/4, 1/2, 1/4] that two central differences leave."""
        s = self._g(y, dt)
        out = s.copy()
        out[1:-1] = 0.25 * s[:-2] + 0.5 * s[1:-1] + 0.25 * s[2:]
        return out


#: the differentiator used unless one is passed
DEFAULT: Differentiator = SavitzkyGolay()
#: light smoothing of the state the model is evaluated at (velocities, rates)
STATE: Differentiator = SavitzkyGolay(width_s=0.01, order=3)
