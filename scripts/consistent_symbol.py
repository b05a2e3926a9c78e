"""Condition numbers of the 3D consistent projection's preconditioner by Fourier analysis.

On a periodic N^3 grid with unit faces, the Q1-P0 operator D M^-1 D^T has the symbol
    A(t) = sum_k sin^2(t_k/2) prod_{j != k} cos^2(t_j/2)
(in units where the 7-point Laplacian is L(t) = 4 sum_k sin^2(t_k/2) and A ~ L/4 near 0).
The preconditioner (src/step/projection.rs, Poisson::precondition_consistent) adds, each
at the wave numbers shifted by its mode, the inverses of
    the compact Laplacian L (the plain solve),
    the Laplacian across two axes only, for the three modes of two axes (the reduced
    hierarchies),
    L itself (one V-cycle) or c / L^2 (the squared solve) for the corner mode,
with every V-cycle replaced by its operator's inverse. The preconditioned symbol is A times
that sum; this prints max / min over the wave numbers where A is not zero.

    .venv/bin/python scripts/consistent_symbol.py

The weight: with face conductance g the code's compact operator is g L, its diagonal 6 g,
and its consistent operator 4 g A (both approximate the same Laplacian). Its preconditioned
symbol, 4 g A (sum 1 / (g L) + w / (g L)^2), is 4 A (sum 1 / L + (w / g) / L^2): so
c = w / g, and w = 8 times the diagonal (CORNER_WEIGHT) is c = 48. The factor 4 leaves the
condition number alone.
"""

import numpy as np


def kappa(n, corner):
    t = 2 * np.pi * np.arange(n) / n
    x, y, z = np.meshgrid(t, t, t, indexing="ij")
    s2 = lambda a: np.sin(a / 2) ** 2
    c2 = lambda a: np.cos(a / 2) ** 2
    a = s2(x) * c2(y) * c2(z) + c2(x) * s2(y) * c2(z) + c2(x) * c2(y) * s2(z)
    lap = lambda p, q, r: 4 * (s2(p) + s2(q) + s2(r))
    pi = np.pi
    with np.errstate(divide="ignore", invalid="ignore"):
        m = 1 / lap(x, y, z)
        m += 1 / (4 * (s2(y + pi) + s2(z + pi)))
        m += 1 / (4 * (s2(x + pi) + s2(z + pi)))
        m += 1 / (4 * (s2(x + pi) + s2(y + pi)))
        lc = lap(x + pi, y + pi, z + pi)
        m += 1 / lc if corner is None else corner / lc**2
        p = a * m
    ok = (a > 1e-12) & np.isfinite(m)
    return p[ok].max() / p[ok].min()


if __name__ == "__main__":
    print("N, one corner V-cycle, squared with weight 16, 32, 48 (the code's), 64, 96")
    for n in (16, 32, 64):
        row = [kappa(n, None)] + [kappa(n, c) for c in (16, 32, 48, 64, 96)]
        print(n, " ".join(f"{k:.1f}" for k in row))
