"""Write the colour pictures in docs/images with the command line, as a user would:

- ``colour_maps.png``: a MIP of a ramp through every colour-map preset (``volviz preview``);
- ``legend_mri.png``: a real MRI volume (nibabel's own ``anatomical.nii``) in MIP and in
  emission-absorption, each with its colour bar and scale bar (``--legend --scale-bar``);
- ``lighting_mri.png``: the same MRI unlit, ``--shading`` and ``--lit`` (a sun and a world).

    .venv/bin/python scripts/make_doc_images.py
"""

from __future__ import annotations

import subprocess
import tempfile
from pathlib import Path

import nibabel.testing
import numpy as np
from PIL import Image, ImageDraw, ImageFont

ROOT = Path(__file__).resolve().parent.parent
IMAGES = ROOT / "docs" / "images"
MAPS = ("grey_ramp", "viridis", "magma", "inferno", "plasma", "cividis", "turbo", "cool_to_warm", "rdbu")


def volviz(*args) -> None:
    subprocess.run([str(ROOT / "volviz"), *map(str, args)], check=True, stdout=subprocess.DEVNULL)


def colour_maps(tmp: Path) -> Path:
    data = np.broadcast_to((1.0 + np.arange(256) / 255.0)[:, None, None], (256, 4, 4)).astype(np.float32)
    np.save(tmp / "ramp.npy", data)
    volviz("import-grid", tmp / "ramp.npy", "--out", tmp / "ramp.vdb")
    font = ImageFont.load_default(size=13)
    rows = []
    for name in MAPS:
        volviz("tf", name, "--range", "1", "2", "--out", tmp / f"{name}.json")
        volviz(
            "preview", tmp / "ramp.vdb", "--tf", tmp / f"{name}.json", "--mode", "mip", "--ortho", "256",
            "--width", "256", "--height", "4", "--view", "0", "0", "1", "--up", "0,1,0", "--out", tmp / f"{name}.png",
        )  # fmt: skip
        strip = Image.open(tmp / f"{name}.png").convert("RGB").resize((384, 18), Image.NEAREST)
        row = Image.new("RGB", (500, 24), (255, 255, 255))
        ImageDraw.Draw(row).text((4, 4), name, font=font, fill=(0, 0, 0))
        row.paste(strip, (110, 3))
        rows.append(row)
    sheet = Image.new("RGB", (500, 24 * len(rows)), (255, 255, 255))
    for n, row in enumerate(rows):
        sheet.paste(row, (0, 24 * n))
    out = IMAGES / "colour_maps.png"
    sheet.save(out, optimize=True)
    return out


def legend_mri(tmp: Path) -> Path:
    mri = Path(nibabel.testing.data_path) / "anatomical.nii"
    volviz("import-grid", mri, "--out", tmp / "mri.vdb")
    common = ("--width", "380", "--height", "320", "--view", "1", "-1.2", "0.6", "--legend", "--scale-bar")
    volviz("preview", tmp / "mri.vdb", "--mode", "mip", "--preset", "viridis", *common, "--out", tmp / "mip.png")
    volviz("preview", tmp / "mri.vdb", "--preset", "inferno", *common, "--out", tmp / "ea.png")
    left, right = Image.open(tmp / "mip.png").convert("RGB"), Image.open(tmp / "ea.png").convert("RGB")
    sheet = Image.new("RGB", (left.width + right.width + 8, left.height), (255, 255, 255))
    sheet.paste(left, (0, 0))
    sheet.paste(right, (left.width + 8, 0))
    out = IMAGES / "legend_mri.png"
    sheet.quantize(colors=255, method=Image.Quantize.MEDIANCUT).save(out, optimize=True)  # a small PNG for the docs
    return out


def lighting_mri(tmp: Path) -> Path:
    mri = Path(nibabel.testing.data_path) / "anatomical.nii"
    volviz("import-grid", mri, "--out", tmp / "mri_l.vdb")
    common = ("--width", "300", "--height", "260", "--view", "1", "-1.2", "0.6", "--preset", "mri")
    lights = ("--light", "sun:-0.7,0.4,-0.6,12", "--world", "0.3,0.3,0.35", "--anisotropy", "0.3")
    panels = {
        "unlit": (),
        "--shading": ("--shading",),
        "--lit": ("--lit", *lights),
    }
    font = ImageFont.load_default(size=14)
    images = []
    for label, options in panels.items():
        path = tmp / f"light_{len(images)}.png"
        volviz("preview", tmp / "mri_l.vdb", *common, *options, "--out", path)
        image = Image.open(path).convert("RGB")
        ImageDraw.Draw(image).text((6, 6), label, font=font, fill=(255, 255, 255))
        images.append(image)
    sheet = Image.new("RGB", (sum(i.width for i in images) + 8 * (len(images) - 1), images[0].height), (255,) * 3)
    for n, image in enumerate(images):
        sheet.paste(image, (n * (image.width + 8), 0))
    out = IMAGES / "lighting_mri.png"
    sheet.quantize(colors=255, method=Image.Quantize.MEDIANCUT).save(out, optimize=True)
    return out


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        for path in (colour_maps(Path(tmp)), legend_mri(Path(tmp)), lighting_mri(Path(tmp))):
            print(f"wrote {path.relative_to(ROOT)} ({path.stat().st_size // 1024} KB)")


if __name__ == "__main__":
    main()
