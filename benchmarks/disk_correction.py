"""Cost of the filtered-disk velocity correction (flow/disk_correction.py) per rotor and exchange.

For the kernel widths of the convergence ladder's levels, on the DTU 10 MW's 16 x 32 actuator
points (hub at 119 m), a sheared and noisy disk velocity and the loads of a C_T = 0.8 disk:

* ``correct``: one call of ``FilteredDiskCorrection.correct`` (what the flow FMU does per
  turbine and exchange), best of ``--repeats`` batches of ``--number`` calls;
* the dense alternative: the same iteration's 19 products (1 spread + 6 x 3) as dense
  (auxiliary x points) float32 matrix-vector products with the kernel matrix S1 A itself, as
  the correction stored it before its operators were factorised, timed now on this machine.
  Its far entries are float32 subnormals (exp(-d^2 / eps^2) < 1.2e-38 where d > 9.3 eps),
  which the processor multiplies tens of times slower than normal numbers: the share grows as
  eps narrows, and so did the correction's cost (the float64 factors have none: their
  smallest entries, exp(-(2 R + 3 eps)^2 / eps^2), are normal doubles).

Prints the auxiliary grid, both times in ms and their ratio.

Usage: python benchmarks/disk_correction.py [--number 20] [--repeats 5]
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # spinning BLAS threads steal a core

import argparse  # noqa: E402
import timeit  # noqa: E402

import numpy as np  # noqa: E402

from helix_cosim.contracts import N_AZIMUTHAL, N_RADIAL  # noqa: E402
from helix_cosim.flow.actuator import polar_points  # noqa: E402
from helix_cosim.flow.disk_correction import (  # noqa: E402
    CORRECTION_ITERATIONS,
    FilteredDiskCorrection,
)
from helix_cosim.study.convergence import LEVELS, level_kernel  # noqa: E402

ROOT, TIP, HUB, RHO = 2.8, 89.15, 119.0, 1.225
#: products per correct(): the blurred load once, then per iteration the free-speed average,
#: the sampling of its remainder and the sampling of the filtered disk's velocity
PRODUCTS = 1 + 3 * CORRECTION_ITERATIONS


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--number", type=int, default=20)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    xyz, r, _ = polar_points((0.0, 600.0, HUB), N_RADIAL, N_AZIMUTHAL, ROOT, TIP)
    area = 2.0 * np.pi * r * (TIP - ROOT) / N_RADIAL / N_AZIMUTHAL
    rng = np.random.default_rng(0)
    u = 7.0 * (xyz[:, 2] / HUB) ** 0.1 + 0.2 * rng.standard_normal(r.size)
    fx = -0.5 * RHO * 0.8 * 9.0**2 * area
    print(f"filtered-disk correction, {r.size} points, best of {args.repeats} x {args.number}")
    for level in LEVELS:
        eps = level_kernel(level)
        corr = FilteredDiskCorrection(xyz[:, 1], xyz[:, 2], area, eps, RHO)
        factored = min(timeit.repeat(lambda c=corr: c.correct(u, fx), number=args.number,
                                     repeat=args.repeats)) / args.number  # fmt: skip
        # the dense kernel matrix as it was stored: S1 A in float32, whose far entries
        # (exp(-d^2 / eps^2) below 1e-38) are subnormal numbers, slow in every product
        d2 = ((corr.aux_y[:, None] - xyz[None, :, 1]) ** 2
              + (corr.aux_z[:, None] - xyz[None, :, 2]) ** 2)  # fmt: skip
        dense = (np.exp(-d2 / eps**2) / (np.pi * eps**2) * area[None, :]).astype(np.float32)
        tiny = np.finfo(np.float32).tiny
        subnormal = np.count_nonzero((dense > 0.0) & (dense < tiny)) / dense.size
        vec_p = rng.random(r.size, dtype=np.float32)
        vec_a = rng.random(corr.n_aux, dtype=np.float32)

        def dense_products(m: np.ndarray = dense, p: np.ndarray = vec_p,
                           a: np.ndarray = vec_a) -> None:
            for k in range(PRODUCTS):  # points -> aux (spread, free speed), aux -> points
                _ = m @ p if k % 3 == 0 else a @ m

        dense_t = min(timeit.repeat(dense_products, number=max(1, args.number // 4),
                                    repeat=args.repeats)) / max(1, args.number // 4)  # fmt: skip
        ny, nz = corr.aux_shape
        print(f"  {level:9s} eps {eps:6.2f} m, aux {ny} x {nz}: correct {1e3 * factored:6.2f} ms;"
              f" dense float32 products {1e3 * dense_t:6.2f} ms (x{dense_t / factored:.1f}; "
              f"{100 * subnormal:.0f} % of the entries subnormal)")


if __name__ == "__main__":
    main()
