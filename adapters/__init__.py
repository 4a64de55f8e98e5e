"""Adapters of warp_isph (installed as ``warp_isph.adapters``): USD export and FMI co-simulation.

The core package never imports this one; each adapter imports its optional
dependency lazily and says which extra to install when it is missing.
"""
