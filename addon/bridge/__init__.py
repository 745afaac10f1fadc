"""What builds and reads Blender data from the bpy-free ``core``: Volume objects and their
materials, OpenVDB files, the imports, scenes as values, Cycles, EEVEE, preview and
reference renders, legends in frames, films and the series bake. Imports ``gpu_shaders``,
``reference`` and ``core``, never ``addon.ui``."""
