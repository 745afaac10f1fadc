"""Blender operators and the Python API behind them (imports bpy)."""
