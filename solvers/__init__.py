"""Standalone reference solvers for thin elastic rods (numpy, scipy, numba only).

Subpackages:
    solvers.der         discrete elastic rods (Bergou et al. 2008/2010), coiling on a belt
    solvers.whip        planar inextensible tapered rod, energy-conserving scheme
    solvers.perversion  static Kirchhoff rod: helices, heteroclinic perversions
    solvers.scales      the coiling study's dimensionless groups (one place)

Nothing here imports mujoco, cv2, rerun or matplotlib.
"""

import os as _os

# numba's on-disk cache fails at import if no writable place is found; give it one.
_os.environ.setdefault("NUMBA_CACHE_DIR", _os.path.join(_os.path.expanduser("~"), ".cache", "coilbench-numba"))
