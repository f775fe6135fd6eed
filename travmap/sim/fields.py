"""Random height fields and block means on [row = y, col = x] grids (m): the building blocks of the
wall generator and of perfect-map references."""

from __future__ import annotations

import math
from typing import Literal

import numpy as np


def downsample_mean(heights: np.ndarray, factor: int) -> np.ndarray:
    """Block means of factor x factor cells, [row = y, col = x] (the surface on a coarser grid).

    Cell (iy, ix) of the result covers cells [factor iy, factor (iy + 1)) x [factor ix, ...)
    of the input, so the origin stays the same; a partial last block is dropped.
    """
    if factor < 1:
        raise ValueError(f"factor must be >= 1, got {factor}")
    ny, nx = (heights.shape[0] // factor) * factor, (heights.shape[1] // factor) * factor
    blocks = heights[:ny, :nx].reshape(ny // factor, factor, nx // factor, factor)
    return blocks.mean(axis=(1, 3))


def gaussian_random_field(
    shape: tuple[int, int],
    resolution_m: float,
    sq_m: float,
    corr_length_m: float,
    rng: np.random.Generator,
    acf: Literal["gaussian", "exponential", "self_affine"] = "gaussian",
    hurst: float = 0.8,
) -> np.ndarray:
    """Zero-mean stationary Gaussian field by FFT synthesis, scaled to exactly ``sq_m``.

    acf: 'gaussian' R(r) = Sq^2 exp(-r^2 / l^2); 'exponential' R(r) = Sq^2
    exp(-r / l); 'self_affine' a power spectrum ~ (1 + (k l / 2 pi)^2)^-(1 + H),
    flat below the roll-off 2 pi / l and self-affine with Hurst H above it.
    For 'gaussian' and 'exponential', l is the 1/e correlation length.
    The field is periodic over the array (the FFT's), shape [row = y, col = x].
    """
    if sq_m < 0 or corr_length_m <= 0:
        raise ValueError(f"sq_m must be >= 0 and corr_length_m > 0, got {sq_m}, {corr_length_m}")
    ny, nx = shape
    kx = 2 * np.pi * np.fft.rfftfreq(nx, d=resolution_m)
    ky = 2 * np.pi * np.fft.fftfreq(ny, d=resolution_m)
    k2 = ky[:, None] ** 2 + kx[None, :] ** 2
    ell = corr_length_m
    if acf == "gaussian":
        psd = np.exp(-k2 * ell**2 / 4.0)
    elif acf == "exponential":
        psd = (1.0 + k2 * ell**2) ** -1.5
    elif acf == "self_affine":
        psd = (1.0 + k2 * (ell / (2 * np.pi)) ** 2) ** -(1.0 + hurst)
    else:
        raise ValueError(f"acf must be 'gaussian', 'exponential' or 'self_affine', got {acf!r}")
    psd[0, 0] = 0.0
    noise = np.fft.rfft2(rng.standard_normal(shape))
    field_ = np.fft.irfft2(noise * np.sqrt(psd), s=shape)
    std = field_.std()
    return field_ * (sq_m / std) if std > 0 else field_


def correlation_length(
    z: np.ndarray, resolution_m: float, threshold: float = 1.0 / math.e
) -> float:
    """Lag (m) where the radially averaged autocorrelation first falls below ``threshold``."""
    z = z - z.mean()
    spectrum = np.abs(np.fft.rfft2(z)) ** 2
    acf = np.fft.irfft2(spectrum, s=z.shape)
    acf /= acf[0, 0]
    ny, nx = z.shape
    dy = np.minimum(np.arange(ny), ny - np.arange(ny))
    dx = np.minimum(np.arange(nx), nx - np.arange(nx))
    r = np.hypot(dy[:, None], dx[None, :])
    bins = np.round(r).astype(int)
    limit = min(ny, nx) // 2
    keep = bins < limit
    radial = np.bincount(bins[keep], acf[keep]) / np.maximum(np.bincount(bins[keep]), 1)
    below = np.flatnonzero(radial < threshold)
    if below.size == 0:
        return math.inf
    i = int(below[0])
    # Linear interpolation between lags i - 1 and i.
    a, b = radial[i - 1], radial[i]
    return (i - 1 + (a - threshold) / (a - b)) * resolution_m
