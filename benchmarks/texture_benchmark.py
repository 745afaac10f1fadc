"""Compact volume textures (#24): memory, upload and draw time, and the image error each
texture precision adds against float32, on the same volume, view and transfer function.

    .venv/bin/python benchmarks/texture_benchmark.py [--size 256] [--resolution 512] [--repeats 3] [--smoke]

Prints a markdown table. The error is the largest and the RMS difference of the frame
against the float32 frame (composite with a colour map, and MIP through a grey ramp over
the data range, where the bound is the format's own quantisation); memory is the volume
texture's (and four such volumes', the issue's "four 128^3 in 16 MB"). The peer is VolViz's
own float32 path on the same input: the table is about what precision costs.
"""

from __future__ import annotations

import argparse
import math

import harness
from harness import timed
from preview_benchmark import errors

SMOKE = {"size": 16, "resolution": 32, "repeats": 1}


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=int, default=256)
    parser.add_argument("--resolution", type=int, default=512)
    parser.add_argument("--repeats", type=int, default=3)
    args = harness.parse_args(parser, SMOKE, argv)

    addon = harness.open_addon()
    from volviz.core import analytic_fields, camera
    from volviz.core import transfer_function as tfm
    from volviz.core.preview_settings import PreviewSettings
    from volviz.core.texture_precision import PRECISIONS

    gpu_info = addon.gpu_shaders.gpu_context.init_gpu()
    raymarch = addon.gpu_shaders.raymarch
    volume = analytic_fields.gaussian_blobs((args.size,) * 3, size=2.0)
    lo, hi = float(volume.data.min()), float(volume.data.max())
    colour = tfm.from_relative((lo, hi), tfm.PRESET_POINTS["viridis"][0], ((0.0, 0.0), (0.1, 0.0), (1.0, 1.0)), 8.0)
    grey = tfm.TransferFunction((lo, hi), ((0.0, (0, 0, 0)), (1.0, (1, 1, 1))), ((0.0, 1.0), (1.0, 1.0)))
    cam = camera.frame_points(volume.world_corners(), args.resolution, args.resolution, fov_x=math.radians(40))
    modes = {"composite": (colour, PreviewSettings()), "mip": (grey, PreviewSettings(mode="mip"))}
    references, rows = {}, []
    for name, precision in PRECISIONS.items():
        upload, _cpu, resources = timed(lambda p=name: raymarch.VolumeResources.create(volume, colour, p), 0)
        row = {"precision": name, "upload": upload, "bytes": precision.bytes_per_voxel}
        for mode, (tf, settings) in modes.items():
            resources.set_transfer_function(tf)
            frame = lambda r=resources, s=settings: raymarch.render_offscreen(r, cam, s)  # noqa: E731
            wall, _cpu, image = timed(frame, args.repeats)
            row[f"{mode}_s"] = wall
            if name == "float32":
                references[mode] = image
            row[f"{mode}_err"] = errors(image[..., :3], references[mode][..., :3])
        rows.append(row)
    mb = 1024.0**2
    columns = ["texture", "bytes/voxel", "MB (one)", "MB (four 128^3)", "upload s", "composite s"]
    columns += ["composite max / RMS error", "MIP s", "MIP max / RMS error (bound)"]
    cells = []
    for row in rows:
        p = PRECISIONS[row["precision"]]
        one = args.size**3 * p.bytes_per_voxel / mb
        four = 4 * 128**3 * p.bytes_per_voxel / mb
        c_rms, c_max = row["composite_err"]
        m_rms, m_max = row["mip_err"]
        cells.append(
            [p.label, p.bytes_per_voxel, f"{one:.0f}", f"{four:.0f}", f"{row['upload']:.3f}"]
            + [f"{row['composite_s']:.3f}", f"{c_max:.2e} / {c_rms:.2e}", f"{row['mip_s']:.3f}"]
            + [f"{m_max:.2e} / {m_rms:.2e} ({p.value_error:.1e})"]
        )
    print(f"\nTexture precision at {args.size}^3, {args.resolution}^2, {gpu_info.renderer}\n")
    print(harness.markdown_table(columns, cells))


if __name__ == "__main__":
    main()
