"""A plain numpy hashed CMAC written from the equations, to cross-check the Rust core.

Geometry (section 4.4): input i is clamped to [lower_i, upper_i] and normalised,
s_i = (x_i - lower_i) / (upper_i - lower_i); layer l is displaced along input i by
o_{l,i} = ((l d_i) mod m) / m of a cell, d = the first n odd numbers coprime with m; the
cell coordinate is a_{l,i} = floor(q s_i + o_{l,i}).

Hash (the documented mixing function of rust/cmac/hash.rs, re-implemented with Python
integers masked to 64 and 32 bits): S_l = low32(mix64(seed + (l+1) G)),
R_i = low32(mix64(mix64(seed ^ P) + (i+1) G)) | 1, key_l = sum_i a_{l,i} R_i mod 2^32,
cell_l = floor(M fmix32(key_l ^ S_l) / 2^32).

Basis: phi has c = norm / sqrt(m) per layer on its cell (2c on a cell two layers hit);
output = phi^T W. Delta rule, eq. (36): dW = gamma (phi zeta^T - nu W) on the active cells.
Eq. (12) integrated: W += h sum_j beta_j f_{k-j}, f_k = gamma (phi_k zeta_k^T - nu W_k) on
the cells active at k (zero elsewhere).
"""

from __future__ import annotations

import math

import numpy as np

MASK64 = (1 << 64) - 1
MASK32 = (1 << 32) - 1
GOLDEN = 0x9E3779B97F4A7C15
MULTIPLIER_STREAM = 0x243F6A8885A308D3


def mix64(z: int) -> int:
    """The splitmix64 finaliser on a 64-bit integer."""
    z &= MASK64
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & MASK64
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & MASK64
    return z ^ (z >> 31)


def fmix32(h: np.ndarray) -> np.ndarray:
    """The murmur3 32-bit finaliser, elementwise on uint64 arrays holding 32-bit values."""
    h = h.astype(np.uint64)
    m32 = np.uint64(MASK32)
    h ^= h >> np.uint64(16)
    h = (h * np.uint64(0x85EBCA6B)) & m32
    h ^= h >> np.uint64(13)
    h = (h * np.uint64(0xC2B2AE35)) & m32
    return h ^ (h >> np.uint64(16))


def layer_salt(seed: int, layer: int) -> int:
    return mix64(seed + (layer + 1) * GOLDEN) & MASK32


def input_multiplier(seed: int, i: int) -> int:
    return (mix64(mix64(seed ^ MULTIPLIER_STREAM) + (i + 1) * GOLDEN) & MASK32) | 1


def default_displacement(inputs: int, layers: int) -> list[int]:
    """The first `inputs` odd numbers coprime with `layers`."""
    out: list[int] = []
    d = 1
    while len(out) < inputs:
        if math.gcd(d, layers) == 1:
            out.append(d)
        d += 2
    return out


# beta_j of W += h sum_j beta_j f_{k-j}, by the number of samples available (start-up).
RULES: dict[str, dict[int, list[float]]] = {
    "rectangle": {1: [1.0]},
    "trapezoid": {1: [1.0], 2: [0.5, 0.5]},
    "adams_bashforth_2": {1: [1.0], 2: [1.5, -0.5]},
    "adams_bashforth_3": {1: [1.0], 2: [1.5, -0.5], 3: [23 / 12, -16 / 12, 5 / 12]},
    "simpson": {1: [1.0], 2: [0.5, 0.5], 3: [5 / 12, 8 / 12, -1 / 12]},
}


class ReferenceCmac:
    """The CMAC of the module docstring, with dense weights W of shape (memory, outputs)."""

    def __init__(
        self,
        lower,
        upper,
        outputs: int = 6,
        layers: int = 400,
        quantization: int = 10,
        memory: int = 40_000,
        norm: float = 0.1,
        seed: int = 0,
    ) -> None:
        self.lower = np.asarray(lower, dtype=float)
        self.upper = np.asarray(upper, dtype=float)
        self.n = self.lower.size
        self.k, self.m, self.q, self.M = outputs, layers, quantization, memory
        self.c = norm / math.sqrt(layers)
        d = np.array(default_displacement(self.n, layers), dtype=np.int64)
        layer = np.arange(layers, dtype=np.int64)[:, None]
        self.offsets = ((layer * d[None, :]) % layers) / layers  # (m, n), in cell widths
        self.salts = np.array([layer_salt(seed, j) for j in range(layers)], dtype=np.uint64)
        self.mult = np.array([input_multiplier(seed, i) for i in range(self.n)], dtype=np.uint64)
        self.W = np.zeros((memory, outputs))

    def coordinates(self, x) -> np.ndarray:
        """a_{l,i} = floor(q s_i + o_{l,i}), shape (m, n)."""
        s = np.clip((np.asarray(x, float) - self.lower) / (self.upper - self.lower), 0.0, 1.0)
        return np.floor(self.q * s[None, :] + self.offsets).astype(np.uint64)

    def cells(self, x) -> np.ndarray:
        """The physical cell of each layer, shape (m,)."""
        a = self.coordinates(x)
        # a < 2^21 and R < 2^32: every product and the sum over n inputs fit in 64 bits.
        key = (a * self.mult[None, :]).sum(axis=1, dtype=np.uint64) & np.uint64(MASK32)
        h = fmix32(key ^ self.salts)
        return ((h * np.uint64(self.M)) >> np.uint64(32)).astype(np.int64)

    def phi(self, x) -> np.ndarray:
        """The dense basis vector, shape (M,): c per layer on its cell."""
        phi = np.zeros(self.M)
        np.add.at(phi, self.cells(x), self.c)
        return phi

    def output(self, x) -> np.ndarray:
        """phi^T W, summed over the layers' cells."""
        return self.c * self.W[self.cells(x)].sum(axis=0)

    def integrand(self, x, zeta, gamma: float, nu: float) -> tuple[np.ndarray, np.ndarray]:
        """The active cells and gamma (phi zeta^T - nu W) on them (eq. 12's right side)."""
        cells, counts = np.unique(self.cells(x), return_counts=True)
        phi = counts * self.c
        return cells, gamma * (np.outer(phi, np.asarray(zeta, float)) - nu * self.W[cells])

    def delta_update(self, x, zeta, gamma: float, nu: float, learn=None) -> None:
        """Eq. (36) on the active cells, all at once from the weights before the update."""
        learn = np.ones(self.k, bool) if learn is None else np.asarray(learn, bool)
        cells, f = self.integrand(x, zeta, gamma, nu)
        self.W[np.ix_(cells, learn)] += f[:, learn]


class ReferenceLearner:
    """Eq. (12) integrated over h by a named rule, with the start-up fallbacks of RULES."""

    def __init__(self, rule: str, cmac: ReferenceCmac) -> None:
        self.table = RULES[rule]
        self.cmac = cmac
        self.past: list[tuple[np.ndarray, np.ndarray]] = []

    def update(self, x, zeta, gamma: float, nu: float, h: float, learn=None) -> None:
        c = self.cmac
        learn = np.ones(c.k, bool) if learn is None else np.asarray(learn, bool)
        self.past.insert(0, c.integrand(x, zeta, gamma, nu))
        del self.past[max(self.table) :]
        beta = self.table[len(self.past)]
        dw = np.zeros_like(c.W)
        for b, (cells, f) in zip(beta, self.past, strict=True):
            dw[cells] += b * f
        c.W[:, learn] += h * dw[:, learn]
