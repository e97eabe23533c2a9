"""The friction defaults, and the tolerances the fast paths and the references share.

What is here decides force closure: the friction defaults (the same values
as ``friction`` in ``config.yaml``; a test checks it), the depth at which a
grasp counts as FC, and the pivoting tolerances of the compiled simplex
kernels, so that every compiled kernel and its HiGHS reference agree on what
"zero" means.

Tolerances that belong to one concept live in its module, each with a
``#:`` comment: mesh repair, decimation and facet tolerances in
:mod:`regrasp.geometry.mesh`, polygon checks in :mod:`regrasp.geometry.polygon`, the shrink,
inset and LP caps of the continuous graph in :mod:`regrasp.continuous` and
:mod:`regrasp.continuous.lp`, and slide sampling in :mod:`regrasp.continuous.plans`
(docs/design.md §5, §7).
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
#: Separating directions the graph enumeration keeps per head (most recently useful
#: first) to reject later subsets of the head without an LP (kernels.enumerate).
CERT_CACHE = 8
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
