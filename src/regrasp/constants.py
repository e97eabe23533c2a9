"""Tolerances and defaults, in one place.

Every numerical threshold used by the package lives here so that the fast
paths and the reference agree on what "zero" means.
"""

#: Default Coulomb friction coefficient.
MU = 0.5
#: Default number of edges of the inscribed friction pyramid (3D).
CONE_EDGES = 8
#: Default relative friction margin: the cone used is ``mu * (1 - margin)``,
#: so a grasp that is force closure only thanks to the last sliver of the
#: friction cone (a marginal grasp) is not counted.
MARGIN = 0.01

#: A grasp is force closure when the LP depth ``t*`` exceeds this value.
DEPTH_TOL = 1e-9
#: The compiled kernel and the reference LP agree on every grasp whose depth
#: is farther than this from zero (the documented tolerance band).
AGREEMENT_BAND = 1e-6
#: Relative tolerance of the rank check on the wrench matrix.
RANK_RTOL = 1e-9

#: Simplex kernel: a ratio-test denominator below this is treated as zero.
PIVOT_EPS = 1e-11
#: Simplex kernel: a multiplier above ``-LAMBDA_EPS`` is treated as >= 0.
LAMBDA_EPS = 1e-12
#: Simplex kernel: iterations before Bland's anti-cycling rule, and the cap
#: after which a grasp is handed to the reference LP.
BLAND_AFTER = 60
MAX_PIVOTS = 400

#: Normals shorter than this are rejected as degenerate.
NORMAL_MIN_NORM = 1e-9
