"""The Blender side of VolViz, in two halves: ``ui`` (what the user sees and touches:
properties, panels, preferences, the import menu and dialogs, the TF editor, the legend
overlay, the draw and frame handlers, the render engine, the stepped operator) over
``bridge`` (what builds and reads Blender data from the bpy-free ``core``: Volume objects,
materials, VDB files, imports, Cycles, EEVEE and reference renders, the series bake). The
interface may import the bridge, never the reverse; both import ``gpu_shaders``,
``reference`` and ``core``, never ``operators`` or ``cli``."""
