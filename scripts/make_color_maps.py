"""Write core/data/color_maps.json from matplotlib's colour-map data.

The extension does not bundle matplotlib (it is large); it ships the tables this
script takes from it, and tests/core/test_color_maps.py checks every entry against
matplotlib again. Run it with the development environment's Python after a
matplotlib upgrade:

    .venv/bin/python scripts/make_color_maps.py
"""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib
import numpy as np

# VolViz name -> (matplotlib name, label). Entries are sRGB display colours.
MAPS = {
    "gray": ("gray", "Grey"),
    "viridis": ("viridis", "Viridis"),
    "magma": ("magma", "Magma"),
    "inferno": ("inferno", "Inferno"),
    "plasma": ("plasma", "Plasma"),
    "cividis": ("cividis", "Cividis"),
    "turbo": ("turbo", "Turbo"),
    "coolwarm": ("coolwarm", "Cool to Warm (Moreland)"),
    "rdbu": ("RdBu", "Red to Blue (diverging)"),
}
ENTRIES = 256
OUT = Path(__file__).resolve().parent.parent / "core" / "data" / "color_maps.json"


def main() -> None:
    tables = {}
    for name, (mpl_name, label) in MAPS.items():
        cmap = matplotlib.colormaps[mpl_name].resampled(ENTRIES)
        rgb = cmap(np.arange(ENTRIES))[:, :3]
        tables[name] = {
            "label": label,
            "source": f"matplotlib {matplotlib.__version__} '{mpl_name}'",
            "srgb": [[round(float(c), 7) for c in row] for row in rgb],
        }
    OUT.write_text(json.dumps({"entries": ENTRIES, "maps": tables}, separators=(",", ":")) + "\n")
    print(f"wrote {OUT} ({len(tables)} maps of {ENTRIES} entries)")


if __name__ == "__main__":
    main()
