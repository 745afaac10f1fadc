"""VolViz core: bpy-free types and numerics (Volume, readers, transfer functions,
camera math, CPU reference integrators, effect analysis).

Nothing in this package may import bpy, gpu or mitsuba;
``tests/project/test_layering.py`` enforces that.
"""
