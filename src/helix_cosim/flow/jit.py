"""Numba compilation options of the LES kernels, in one place so that they cannot drift apart.

Every kernel is cached on disk (``cache=True``): the first import compiles, later processes
load the machine code (the study's run processes and the FMUs rely on this).
"""

from __future__ import annotations

#: kernels that must stay exact to round-off (projection, divergence, gradient, interpolation,
#: actuator spreading and sampling): IEEE arithmetic, so that the divergence-free and
#: conservation tests hold to ~1e-15.
EXACT = {"cache": True}

#: stencil kernels (momentum, SGS, wall stress, RK update): fastmath, but without "nnan" and
#: "ninf", so that NaNs survive and the blow-up check sees them.
FAST = {"cache": True, "fastmath": {"nsz", "arcp", "contract", "reassoc"}}
