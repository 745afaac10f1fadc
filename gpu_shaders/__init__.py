"""GPU passes: GLSL sources, shader variants and the Python that runs them (imports gpu)."""
