"""VolViz core: bpy-free types and numerics (Volume, readers, transfer functions,
camera math, CPU reference integrators, effect analysis).

Nothing in this package may import bpy, gpu or mitsuba;
``tests/test_core_layering.py`` enforces that.
"""
