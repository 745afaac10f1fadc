"""The defaults that several layers share, named once: the operators' dialogs, the
command line's flags and the Python API all start from these."""

# Voxels along the longest side of the box particles and meshes are resampled into.
RESOLUTION = 128
# The transfer function a new volume starts with (``transfer_function.PRESET_LABELS``).
PRESET = "grey_ramp"
# The render style a new volume starts with (``volume_object`` / ``cycles_material``):
# emission-absorption, what the viewport preview and the VolViz engine composite, so the
# viewport and F12 in Cycles or EEVEE show the same thing without a light (scattering
# needs lights and, in the viewport, the lit preview).
STYLE = "emission"
# Where particles and meshes are resampled: the GPU pass, or the NumPy reference.
BACKEND = "gpu"
BACKENDS = ("gpu", "cpu")
# The reference check (``volviz check``): it adds runs until a relative bias of the image mean
# this large would be detected with probability CHECK_DETECTION_POWER, at most CHECK_MAX_RUNS
# runs per renderer.
CHECK_DETECT_BIAS = 0.01
CHECK_DETECTION_POWER = 0.95
CHECK_MAX_RUNS = 32
# Samples per pixel of each of the check's runs, and the fewest runs per renderer.
CHECK_SPP = 32
CHECK_RUNS = 4
# Samples per pixel of a final frame (Cycles, EEVEE, Mitsuba) when none is asked for.
RENDER_SPP = 64
