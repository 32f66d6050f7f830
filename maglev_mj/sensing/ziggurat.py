"""Standard normal numbers from a numpy bit generator's raw 64-bit words, compiled: the sensors'
noise after the first block (:meth:`maglev_mj.sensing.sensors.Sensors.next_noise_block`).

The ziggurat method of Marsaglia and Tsang (2000), in the 64-bit form numpy's own
``Generator.standard_normal`` uses: 256 layers of equal area under ``f(x) = exp(-x^2 / 2)``,
the base layer with the tail beyond ``r``. One word gives the layer (8 bits), the sign (1 bit)
and a 52-bit uniform ``u``; ``x = u X_i / 2^52`` is returned when it lies inside the layer's
rectangle that is wholly under the curve (``x < X_{i+1}``, 98.8 % of draws); otherwise the wedge
is accepted with probability ``(f(x) - f(X_i)) / (f(X_{i+1}) - f(X_i))``, and in the base layer
a tail value ``r + e`` by Marsaglia's exponential method. Exact in distribution (up to the
tables' float64 rounding) like numpy's, about four times faster on a block of the sensors'
noise (numpy's per-number dispatch through the bit generator and a second pass for the
scaling are what it saves): the words come from ``random_raw`` in batches, each number is
scaled as it is written. The numbers are not numpy's (other tables, another use of the bits).
"""

from __future__ import annotations

import math

import numba
import numpy as np

_LAYERS = 256
#: right edge of the base layer's rectangle and the area of each layer, for 256 layers
#: (Marsaglia and Tsang 2000; the tables below close the top layer on x = 0 to 1e-13)
_R = 3.6541528853610088
_V = 4.92867323399e-3
_BATCH_WORDS = 1 << 16     # raw words fetched per batch (512 kB, cache-resident)
_MIN_WORDS = 64            # words a batch must still hold to start a number (a rejection takes 2-3)


def _tables() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(w, k, f): per layer i, ``w[i] = X_i / 2^52``, the acceptance bound ``k[i] =
    floor(2^52 X_{i+1} / X_i)`` and ``f[i] = f(X_i)``, with ``X_0 = v / f(r)`` (the base layer's
    width, tail included), ``X_1 = r``, ``X_{i+1} = f^-1(f(X_i) + v / X_i)``, ``X_256 = 0``."""
    f = lambda x: math.exp(-0.5 * x * x)  # noqa: E731
    x = [_V / f(_R), _R]
    for _ in range(2, _LAYERS):
        x.append(math.sqrt(-2.0 * math.log(f(x[-1]) + _V / x[-1])))
    x.append(0.0)
    X = np.array(x)
    w = X[:_LAYERS] / 2.0 ** 52
    k = np.floor(2.0 ** 52 * X[1:] / X[:_LAYERS]).astype(np.uint64)
    fx = np.array([f(v) for v in X])
    return w, k, fx


_W, _K, _F = _tables()


@numba.njit(cache=True)
def _fill(out, start, scale, raw, w, k, fx, r):
    """Numbers ``out[start:]`` (flat), each times ``scale``, from the words ``raw``; returns the
    next index of ``out`` to fill (``out.size`` when done). Stops before a number when fewer than
    ``_MIN_WORDS`` words are left (and, should a run of rejections use them all, drops it)."""
    n_raw = raw.shape[0]
    j = 0
    i = start
    inv_r = 1.0 / r
    to_unit = 1.0 / 9007199254740992.0   # 2^-53: a word's top 53 bits as a uniform in [0, 1)
    while i < out.shape[0] and n_raw - j >= _MIN_WORDS:
        while j < n_raw:
            word = raw[j]
            j += 1
            layer = np.int64(word & np.uint64(0xFF))
            word >>= np.uint64(8)
            negative = (word & np.uint64(1)) != 0
            u = (word >> np.uint64(1)) & np.uint64(0x000FFFFFFFFFFFFF)
            x = np.float64(u) * w[layer]
            if u < k[layer]:
                out[i] = scale * (-x if negative else x)
                i += 1
                break
            if layer == 0:  # the tail beyond r: r + e, e ~ exp(r) accepted with exp(-e^2 / 2)
                found = False
                xx = 0.0
                while j + 1 < n_raw:
                    xx = -inv_r * math.log1p(-np.float64(raw[j] >> np.uint64(11)) * to_unit)
                    yy = -math.log1p(-np.float64(raw[j + 1] >> np.uint64(11)) * to_unit)
                    j += 2
                    if yy + yy > xx * xx:
                        found = True
                        break
                if found:
                    out[i] = scale * (-(r + xx) if negative else r + xx)
                    i += 1
                break
            if j < n_raw:  # the wedge between the curve and the rectangle's inner part
                y = fx[layer] + (fx[layer + 1] - fx[layer]) * (np.float64(raw[j] >> np.uint64(11)) * to_unit)
                j += 1
                if y < math.exp(-0.5 * x * x):
                    out[i] = scale * (-x if negative else x)
                    i += 1
                    break
            # rejected: the next word starts the number again
    return i


def standard_normal_into(bit_generator, out: np.ndarray, scale: float = 1.0) -> None:
    """Fill the float64 array ``out`` (C-contiguous, any shape) with ``scale`` times independent
    standard normal numbers drawn from ``bit_generator`` (a numpy ``BitGenerator``, advanced)."""
    if out.dtype != np.float64 or not out.flags.c_contiguous:
        raise ValueError(f"out must be a C-contiguous float64 array, not {out.dtype} with flags {out.flags}")
    flat = out.reshape(-1)
    i = 0
    while i < flat.size:
        need = min(_BATCH_WORDS, int((flat.size - i) * 1.02) + 2 * _MIN_WORDS)
        i = _fill(flat, i, float(scale), bit_generator.random_raw(need), _W, _K, _F, _R)
