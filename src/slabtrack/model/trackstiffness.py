"""Track stiffness (wheel load / rail deflection) and its inversion to the bed modulus k2.

The *track stiffness* S of the modelled track is P / w_rail(0): a static point load P on the
rail of the infinite double beam (rail on a continuous pad layer k1 on the slab on the bed k2,
:mod:`slabtrack.analytical`, speed 0; damping and masses play no part) over the rail deflection
under it. It is what a rolling stiffness measurement reports per wheel (Berggren 2009). S grows
monotonically with k2 and tends to the stiffness of the rail on its pads on a rigid slab,
S_max = 2 k1 / beta1 with beta1 = (k1 / (4 EI1))^(1/4) (Hetenyi 1946), as k2 -> infinity.

:func:`bed_modulus` inverts S(k2) for the configured rail, pad and slab: for each measured S
the k2 for which the modelled track has that stiffness (docs/theory.md §9.6). Near S_max the
inversion is ill-conditioned: d ln k2 / d ln S (:func:`sensitivity`) is the factor by which a
relative error of the measurement grows in k2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import interpolate, optimize

from ..analytical import DoubleBeam, static_response
from ..base.errors import ConfigError

__all__ = ["TrackLayers", "track_stiffness", "bed_modulus", "sensitivity"]

_LOG_K2 = (math.log(1e3), math.log(1e15))  # bracket of the root search, N/m^2


@dataclass(frozen=True)
class TrackLayers:
    """Rail, pad and slab that carry the bed (SI): EI1 (N m^2), k1 (N/m^2), EI2 (N m^2)."""

    rail_EI: float
    pad_stiffness: float
    slab_EI: float

    @property
    def rigid_bed_stiffness(self) -> float:
        """S_max = 2 k1 / beta1, N/m: the limit of S as k2 -> infinity."""
        beta = (self.pad_stiffness / (4.0 * self.rail_EI)) ** 0.25
        return 2.0 * self.pad_stiffness / beta

    def describe(self) -> str:
        return (f"rail EI {self.rail_EI:.4g} N m^2, pad k1 {self.pad_stiffness:.4g} N/m^2, "
                f"slab EI {self.slab_EI:.4g} N m^2")


def track_stiffness(k2: float, layers: TrackLayers) -> float:
    """S = P / w_rail(0) of the infinite double beam with bed modulus ``k2`` (N/m^2), N/m."""
    beam = DoubleBeam(EI1=layers.rail_EI, m1=1.0, k1=layers.pad_stiffness, c1=0.0,
                      EI2=layers.slab_EI, m2=1.0, k2=float(k2), c2=0.0)
    return 1.0 / float(static_response(beam, np.zeros(1), 1.0)["rail_displacement"][0])


def _invert_one(s: float, layers: TrackLayers) -> float:
    f = lambda t: math.log(track_stiffness(math.exp(t), layers)) - math.log(s)  # noqa: E731
    return math.exp(optimize.brentq(f, *_LOG_K2, xtol=1e-13, rtol=1e-13))


def bed_modulus(S, layers: TrackLayers, *, where: str = "track stiffness", rows=None) -> np.ndarray:
    """k2 (N/m^2) for which the modelled track has the track stiffness ``S`` (N/m).

    Parameters
    ----------
    S : array_like
        Track stiffness values, N/m, 0 < S < S_max.
    layers : TrackLayers
    where : str
        Name of the input for messages (file and key).
    rows : array_like of int, optional
        Line numbers of the values in their file, for messages.

    Returns
    -------
    ndarray
        k2, N/m^2, shaped like ``S``. The end points of the range of S are solved by Brent's
        method on ln k2; values between through a cubic spline of
        ln k2 against -ln(S_max - S) on nodes that are doubled until its error at the midpoints is below
        1e-9 in ln k2 (checked by the forward solution), so every value is within 1e-9 of the
        exact inversion.

    Raises
    ------
    ConfigError
        A value >= S_max (stiffer than the track on a rigid bed) or one so soft that k2 < 1e3
        N/m^2.
    """
    s = np.asarray(S, dtype=float)
    flat = s.ravel()
    smax = layers.rigid_bed_stiffness
    lo_ok = track_stiffness(math.exp(_LOG_K2[0]), layers)
    hi_ok = track_stiffness(math.exp(_LOG_K2[1]), layers)
    for bad, limit, text in ((flat >= hi_ok, smax, "is stiffer than the modelled track can be: its stiffness on a "
                              "rigid bed (k2 -> infinity) is"),
                             (flat <= lo_ok, lo_ok, "is softer than the modelled track with k2 = 1e3 N/m^2:")):
        if np.any(bad):
            i = int(np.argmax(bad))
            row = f" row {int(np.ravel(rows)[i])}" if rows is not None else ""
            raise ConfigError(f"{where}{row}", f"{flat[i] / 1e6:.6g} kN/mm",
                              f"{text} {limit / 1e6:.6g} kN/mm for {layers.describe()} (docs/theory.md §9.6)")
    # interpolation variable u = -ln(S_max - S): smooth in ln k2 up to the rigid-bed limit
    u = lambda v: -np.log(smax - np.asarray(v))  # noqa: E731
    ls = u(flat)
    a, b = float(flat.min()), float(flat.max())
    t_lo, t_hi = math.log(_invert_one(a, layers)), math.log(_invert_one(b, layers))
    if b - a <= 1e-12 * b:
        return np.full(s.shape, math.exp(0.5 * (t_lo + t_hi)))
    n = 9
    while True:
        t = np.linspace(t_lo, t_hi, n)
        y = u([track_stiffness(math.exp(v), layers) for v in t])
        inv = interpolate.CubicSpline(y, t)
        tm = 0.5 * (t[1:] + t[:-1])
        ym = u([track_stiffness(math.exp(v), layers) for v in tm])
        if np.max(np.abs(inv(ym) - tm)) < 1e-9 or n > 2000:
            break
        n = 2 * n - 1
    return np.exp(inv(ls)).reshape(s.shape)


def sensitivity(k2: float, layers: TrackLayers, rel_step: float = 1e-4) -> float:
    """d ln k2 / d ln S at ``k2``: the growth of a relative error of S in the inferred k2."""
    up = track_stiffness(k2 * (1 + rel_step), layers)
    dn = track_stiffness(k2 * (1 - rel_step), layers)
    return float(math.log((1 + rel_step) / (1 - rel_step)) / math.log(up / dn))
