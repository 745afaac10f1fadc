"""The Blender side of VolViz: property groups, panels, the viewport draw handler and
the playback cache, and the bridge between bpy and the bpy-free ``core`` (Volume
objects, materials, VDB files, imports, Cycles and reference renders, the series
bake). Imports ``gpu_shaders``, ``reference`` and ``core``, never ``operators`` or ``cli``."""
