"""``docs/notebooks/quickstart.ipynb`` executed as a reader runs it (nbclient, an ipykernel of
this environment, its own Blender session in an isolated user folder): every cell runs, each
image cell shows its volume (a PNG whose pixels differ from the background over a part of the
image) and each check says PASS."""

import base64
import io
import os
from pathlib import Path

import numpy as np
import pytest

from tolerances import NOTEBOOK_IMAGE_FILL

pytestmark = [pytest.mark.gpu, pytest.mark.cycles, pytest.mark.mitsuba, pytest.mark.slow]

NOTEBOOK = Path(__file__).resolve().parents[2] / "docs" / "notebooks" / "quickstart.ipynb"


def _pngs(cell) -> list:
    from PIL import Image

    return [
        np.asarray(Image.open(io.BytesIO(base64.b64decode(out["data"]["image/png"]))).convert("RGB"), dtype=np.float64)
        for out in cell.get("outputs", [])
        if "image/png" in out.get("data", {})
    ]


def _text(cell) -> str:
    return "".join(out.get("text", "") for out in cell.get("outputs", []) if out.get("output_type") == "stream")


def test_the_quickstart_notebook_runs_and_shows_its_volumes(tmp_path):
    import nbclient
    import nbformat

    notebook = nbformat.read(NOTEBOOK, as_version=4)
    env_home = tmp_path / "blender-home"
    os.environ["VOLVIZ_BLENDER_HOME"] = str(env_home)  # the kernel inherits it: its own Blender session
    try:
        client = nbclient.NotebookClient(
            notebook, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}
        )
        client.execute()
    finally:
        del os.environ["VOLVIZ_BLENDER_HOME"]
    cells = [c for c in notebook.cells if c.cell_type == "code"]
    images = [image for cell in cells for image in _pngs(cell)]
    assert len(images) == 6  # three previews, three Cycles frames
    for image in images:
        background = image[0, 0]
        differs = np.abs(image - background).max(axis=2) > 8
        assert differs.mean() > NOTEBOOK_IMAGE_FILL, differs.mean()
    verdicts = [_text(c).split()[0] for c in cells if "_check = " in "".join(c.source)]
    assert verdicts == ["PASS", "PASS", "PASS"], [_text(c) for c in cells]
    assert (tmp_path / "quickstart-output" / "mri.blend").is_file()
