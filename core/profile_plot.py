"""A line profile (``core.probing.Profile``) as a PNG plot: the distance along the line
against the field, with their units (ParaView's Plot Over Line view)."""

from __future__ import annotations

from pathlib import Path


def plot_profile(profile, path, length_unit: str = "m") -> Path:
    """Write ``profile`` as a PNG at ``path``; the x axis in ``length_unit`` (the world's)."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot as plt

    path = Path(path)
    figure, axes = plt.subplots(figsize=(6.4, 3.6), dpi=100)
    axes.plot(profile.distance, profile.values, color="#1f77b4")
    start = ", ".join(f"{v:.4g}" for v in profile.start)
    end = ", ".join(f"{v:.4g}" for v in profile.end)
    axes.set_xlabel(f"distance from ({start}) towards ({end}) [{length_unit}]")
    axes.set_ylabel(f"{profile.field_name} [{profile.units}]" if profile.units else profile.field_name)
    axes.grid(True, alpha=0.3)
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path)
    plt.close(figure)
    return path
