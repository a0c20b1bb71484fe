"""sphfsi's WCSPH fluid solver (2D and 3D), in Numba.

Numba's threading layer defaults here to OpenMP. With Debian 12's oneTBB 2021.8 (installed with
dolfinx) Numba's TBB layer leaks memory on every parallel launch and slows down steadily (about
60 MB and a tenfold slow-down over 3000 SPH steps, measured); the OpenMP layer does neither.
Set NUMBA_THREADING_LAYER to choose another.
"""

import os

import numba

if "NUMBA_THREADING_LAYER" not in os.environ:
    try:
        from numba.np.ufunc import omppool  # noqa: F401

        numba.config.THREADING_LAYER = "omp"
    except ImportError:
        numba.config.THREADING_LAYER = "workqueue"
