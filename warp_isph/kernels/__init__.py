"""Warp kernels of warp_isph.

Every ``@wp.kernel`` lives in one of the modules of this package, grouped by
the pass they belong to; the small ``@wp.func`` maths (SPH kernel functions
and pairwise terms) lives in :mod:`warp_isph.kernels.sph`.

One set of kernels serves 2D and 3D: positions are always ``wp.vec3`` (the
out-of-plane coordinate of a 2D run is 0) and the dimension only enters the
kernel normalisation constant, which the host passes in.
"""
