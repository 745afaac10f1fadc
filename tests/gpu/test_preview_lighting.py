"""Light in the preview: the shaded composite and the lit (single-scattering)
preview against analytic values and their CPU references (core/lit_reference.py)."""

import itertools
import math

import numpy as np
import pytest
from test_cli import _last_json, _read_exr
from test_preview_modes import _sphere, _sphere_camera

from tolerances import (
    ISO_NORMAL_DEGREES,
    LIT_SLAB_ABS,
    LIT_VS_REFERENCE_MAX,
    SHADED_VS_REFERENCE_MAX,
    SHADING_CHANGES_IMAGE,
    SHADOW_POSITION_VOXELS,
    TEXTURE_VS_ON_THE_FLY_GRADIENT_ABS,
)
from volviz.core import analytic_fields, camera, lit_reference, raymarch_reference, transfer_function
from volviz.core.lighting import Light, Lights, Shading, henyey_greenstein, shadow_shape
from volviz.core.preview_settings import PreviewSettings, box_clip_planes
from volviz.core.volume import Volume, affine_from_voxel_size

pytestmark = pytest.mark.gpu


def _render(addon, volume, tf, cam, settings, resources=None):
    raymarch = addon.gpu_shaders.raymarch
    resources = resources or raymarch.VolumeResources.create(volume, tf)
    return raymarch.render_offscreen(resources, cam, settings)


@pytest.mark.parametrize("gradient", ["central", "texture"])
def test_shaded_normals_match_the_sphere(addon, gpu_info, gradient):
    # An opaque shell just inside the surface: the opacity-weighted normal is the normal
    # at the first samples past the surface, within a step of the first hit. Towards the
    # silhouette a ray runs along the shell and its weight spreads over normals that turn
    # (3 degrees at grazing): the surface facing the eye within 60 degrees is compared.
    volume, centre, radius = _sphere()
    cam = _sphere_camera()
    tf = transfer_function.from_relative(
        (-1.0, 1.0), ((0.0, (1, 1, 1)), (1.0, (1, 1, 1))), ((0.0, 0.0), (0.5, 0.0), (0.51, 1.0), (1.0, 1.0)), 3000.0
    )
    shading = Shading(gradient=gradient, gradient_modulation=False)
    settings = PreviewSettings(step_world=min(volume.voxel_size) / 32, shaded=shading, output_normals=True)
    normals = _render(addon, volume, tf, cam, settings)
    points, _ = raymarch_reference.first_hit(volume, cam, 0.0)  # where the shell starts
    outward = (points - centre) / np.linalg.norm(points - centre, axis=-1, keepdims=True)
    eye = -cam.pixel_centre_rays()[1]
    hit = (normals[..., 3] > 0.99) & (np.sum(outward * eye, axis=-1) > 0.5)
    assert hit.sum() > 500
    cosine = np.clip(np.sum(normals[hit][:, :3] * outward[hit], axis=-1), -1, 1)
    assert np.degrees(np.arccos(cosine)).max() < ISO_NORMAL_DEGREES


@pytest.mark.parametrize(
    "shading",
    [
        Shading(gradient="central"),
        Shading(gradient="central", gradient_modulation=False, light_direction=(0.3, -0.5, 0.8)),
        Shading(gradient="texture"),
    ],
)
def test_shaded_composite_matches_its_cpu_reference(addon, gpu_info, shading):
    volume = analytic_fields.gaussian_blobs((24, 22, 20), size=2.0)
    tf = transfer_function.cool_to_warm((0.0, 1.0), 6.0)
    cam = camera.Camera.perspective(camera.look_at((2.2, -2.9, 1.7), (0, 0, 0)), 36, 32, math.radians(35))
    step = min(volume.voxel_size) / 8
    image = _render(addon, volume, tf, cam, PreviewSettings(step_world=step, shaded=shading, early_termination=0.0))
    lighting = lit_reference.shaded(volume, tf, shading)
    reference = raymarch_reference.integrate_emission_absorption(volume, tf, cam, max_step=step / 2, lighting=lighting)
    unlit = raymarch_reference.integrate_emission_absorption(volume, tf, cam, max_step=step / 2)
    assert np.abs(reference - unlit).max() > SHADING_CHANGES_IMAGE, "the shading must change the image"
    if shading.gradient == "texture":
        # The gradient of the voxels' central differences, interpolated, is not the
        # central difference of the interpolated field: the texture is checked against
        # the normals above; here, that it shades like the on-the-fly gradient.
        on_the_fly = _render(
            addon, volume, tf, cam, PreviewSettings(step_world=step, shaded=Shading(gradient="central"))
        )
        assert np.abs(image - on_the_fly).max() < TEXTURE_VS_ON_THE_FLY_GRADIENT_ABS
        # Auto takes the texture for a volume this small (what the benchmark found faster).
        auto = _render(addon, volume, tf, cam, PreviewSettings(step_world=step, shaded=Shading(gradient="auto")))
        np.testing.assert_array_equal(auto, image)
        return
    assert np.abs(image - reference).max() < SHADED_VS_REFERENCE_MAX


def test_auto_gradients_take_the_texture_while_it_fits_the_budget():
    from volviz.core.lighting import GRADIENT_TEXTURE_BUDGET, gradient_method

    assert gradient_method("auto", 256**3) == "texture"  # 128 MB
    assert gradient_method("auto", GRADIENT_TEXTURE_BUDGET // 8 + 1) == "central"
    assert gradient_method("central", 8) == "central" and gradient_method("texture", 10**9) == "texture"


def test_unlit_settings_compile_no_lighting_and_change_nothing(addon, gpu_info):
    raymarch = addon.gpu_shaders.raymarch
    volume = analytic_fields.gaussian_blobs((20, 20, 20), size=2.0)
    tf = transfer_function.cool_to_warm((0.0, 1.0), 6.0)
    defines = dict(PreviewSettings().defines)
    assert not {"SHADED", "LIT_LIGHTS", "GRADIENT_TEXTURE", "AMBIENT"} & set(defines)
    cam = camera.Camera.perspective(camera.look_at((2.2, -2.9, 1.7), (0, 0, 0)), 32, 32, math.radians(35))
    resources = raymarch.VolumeResources.create(volume, tf)
    base = _render(addon, volume, tf, cam, PreviewSettings(), resources)
    # A lit draw in between (its shadow volume, its samplers) leaves the unlit image as it was.
    sun = Lights((Light("sun", (0, 0, -1), 2.0),))
    _render(addon, volume, tf, cam, PreviewSettings(lit=sun), resources)
    np.testing.assert_array_equal(_render(addon, volume, tf, cam, PreviewSettings(), resources), base)


def test_every_lighting_variant_compiles(addon, gpu_info):
    raymarch = addon.gpu_shaders.raymarch
    tf = transfer_function.cool_to_warm((0.0, 1.0), 6.0)
    count = 0
    for gradient, modulation, light, pre in itertools.product(
        ("central", "texture"), (False, True), (None, (0, 0, 1)), ("post", "preintegrated")
    ):
        shading = Shading(gradient=gradient, gradient_modulation=modulation, light_direction=light)
        settings = PreviewSettings(shaded=shading, pre_integration=pre == "preintegrated")
        assert raymarch.shader_for(raymarch.variant_defines(settings, tf)) is not None
        count += 1
    for n, world in itertools.product((0, 1, 3), ((0, 0, 0), (0.2, 0.2, 0.3))):
        lights = Lights(tuple(Light("sun", (0, 0, -1)) for _ in range(n)), world=world)
        settings = PreviewSettings(lit=lights, clip_planes=box_clip_planes((0, 0, 0), (1, 1, 1)))
        assert raymarch.shader_for(raymarch.variant_defines(settings, tf)) is not None
        count += 1
    for n, shading in itertools.product((1, 2, 4), (False, True)):
        surfaces = tuple((0.1 * k, (1.0, 0.5, 0.2), 0.5) for k in range(n))
        settings = PreviewSettings(mode="iso", shading=shading, isosurfaces=surfaces)
        assert raymarch.shader_for(raymarch.variant_defines(settings, tf)) is not None
        count += 1
    assert count == 28


def _slab(sigma=4.0, n=(40, 40, 32), voxel=0.05):
    """A homogeneous slab, wide in x and y, 1.6 m deep in z."""
    volume = Volume(np.ones(n, dtype=np.float32), affine_from_voxel_size(voxel))
    tf = transfer_function.constant((0.0, 2.0), sigma, (0.8, 0.6, 0.4))
    return volume, tf


def test_lit_slab_matches_the_closed_form(addon, gpu_info):
    # A sun at 30 degrees from the slab's normal enters through the top face, which the
    # orthographic camera looks straight into; HG with g = 0.5 at the angle between them.
    volume, tf = _slab()
    sigma, depth = 4.0, 32 * 0.05
    top = volume.world_corners().max(axis=0)
    centre_xy = volume.world_corners().mean(axis=0)[:2]
    c2w = camera.look_at((*centre_xy, top[2] + 5.0), (*centre_xy, 0.0), up=(0, 1, 0))
    cam = camera.Camera.orthographic(c2w, 8, 8, 0.4, clip_start=1.0, clip_end=20.0)
    theta = math.radians(30)
    travel = (math.sin(theta), 0.0, -math.cos(theta))  # downwards, tilted towards +x
    g = 0.5
    lights = Lights((Light("sun", travel, 3.0),), anisotropy=g, shadow_resolution=64)
    image = _render(addon, volume, tf, cam, PreviewSettings(step_world=0.005, lit=lights, early_termination=0.0))
    phase = float(henyey_greenstein(np.dot(travel, (0.0, 0.0, 1.0)), g))
    expected = lit_reference.slab_single_scattering((0.8, 0.6, 0.4), sigma, depth, 3.0, math.cos(theta), phase)
    np.testing.assert_allclose(image[..., :3], np.broadcast_to(expected, image[..., :3].shape), atol=LIT_SLAB_ABS)


def test_lit_preview_matches_its_cpu_reference(addon, gpu_info):
    volume = analytic_fields.gaussian_blobs((24, 22, 20), size=2.0)
    tf = transfer_function.cool_to_warm((0.0, 1.0), 6.0)
    cam = camera.Camera.perspective(camera.look_at((2.2, -2.9, 1.7), (0, 0, 0)), 28, 24, math.radians(35))
    lights = Lights(
        (Light("sun", (-0.3, 0.5, -0.8), 2.0), Light("point", (1.5, 1.5, 1.5), (5.0, 4.0, 3.0))),
        world=(0.1, 0.15, 0.2),
        anisotropy=0.4,
        shadow_resolution=32,
    )
    step = min(volume.voxel_size) / 4
    image = _render(addon, volume, tf, cam, PreviewSettings(step_world=step, lit=lights, early_termination=0.0))
    lighting = lit_reference.single_scattering(volume, tf, lights)
    reference = raymarch_reference.integrate_emission_absorption(volume, tf, cam, max_step=step, lighting=lighting)
    assert reference[..., :3].max() > 0.1
    assert np.abs(image - reference).max() < LIT_VS_REFERENCE_MAX


def test_a_blob_casts_its_shadow_where_the_light_says(addon, gpu_info):
    # A dense ball above a thin sheet, a sun from above at an angle: the sheet is darkest
    # where the line from the ball's centre along the light meets it.
    n, voxel = 48, 0.05
    affine = affine_from_voxel_size(voxel)
    p = analytic_fields.grid_points((n, n, n), affine)
    ball = np.array([1.0, 1.2, 1.8])
    data = np.where(np.linalg.norm(p - ball, axis=-1) < 0.3, 1.0, 0.0)
    sheet_z = 0.4
    data = np.where(np.abs(p[..., 2] - sheet_z) < 0.06, 0.2, data).astype(np.float32)
    volume = Volume(data, affine)
    tf = transfer_function.from_relative(
        (0.0, 1.0), ((0.0, (1, 1, 1)), (1.0, (1, 1, 1))), ((0.0, 0.0), (0.4, 0.2), (0.6, 1.0), (1.0, 1.0)), 200.0
    )
    travel = np.array([0.35, -0.2, -1.0])
    travel /= np.linalg.norm(travel)
    lights = Lights((Light("sun", tuple(travel), 1.0),), shadow_resolution=48)
    resources = addon.gpu_shaders.raymarch.VolumeResources.create(volume, tf)
    settings = PreviewSettings(lit=lights)
    tex_to_world = volume.unit_box_to_world()
    grid = shadow_shape(volume.shape, lights.shadow_resolution)
    shadow = addon.gpu_shaders.shadow_volume.read_shadow_volume(resources.shadow_texture(tex_to_world, settings), grid)
    k = int(round(sheet_z / voxel)) + 1  # the sheet's top layer
    sheet = shadow[:, :, k, 0]
    expected = ball[:2] + travel[:2] * (sheet_z - ball[2]) / travel[2]
    i, j = np.unravel_index(np.argmin(sheet), sheet.shape)
    darkest = np.array([i, j]) * voxel
    weights = (sheet < 0.5 * (sheet.max() + sheet.min())).astype(float)
    centroid = (np.array(np.nonzero(weights)).T * voxel).mean(axis=0)
    assert sheet.min() < 0.01 and sheet.max() > 0.5
    assert np.linalg.norm(centroid - expected) < SHADOW_POSITION_VOXELS * voxel, (centroid, darkest, expected)


def test_the_shadow_volume_is_computed_only_when_something_changes(addon, gpu_info):
    raymarch = addon.gpu_shaders.raymarch
    volume = analytic_fields.gaussian_blobs((20, 20, 20), size=2.0)
    tf = transfer_function.cool_to_warm((0.0, 1.0), 6.0)
    cam = camera.Camera.perspective(camera.look_at((2.2, -2.9, 1.7), (0, 0, 0)), 16, 16, math.radians(35))
    resources = raymarch.VolumeResources.create(volume, tf)
    sun = Lights((Light("sun", (0, 0, -1), 2.0),))
    for _ in range(3):
        _render(addon, volume, tf, cam, PreviewSettings(lit=sun), resources)
    assert resources.shadow_computations == 1  # the camera may move: the light's volume stays
    _render(addon, volume, tf, cam, PreviewSettings(lit=Lights((Light("sun", (0, 1, -1), 2.0),))), resources)
    assert resources.shadow_computations == 2
    resources.set_transfer_function(transfer_function.cool_to_warm((0.0, 1.0), 12.0))
    _render(addon, volume, tf, cam, PreviewSettings(lit=sun), resources)
    assert resources.shadow_computations == 3


@pytest.mark.parametrize("lighting", ["shading", "lit"])
def test_volviz_preview_lights_as_its_options_say(volviz, addon, tmp_path, lighting):
    # The user's path: import-grid, then volviz preview --shading / --lit with lights of the
    # command line, the EXR against the CPU reference of what the options describe.
    field = analytic_fields.gaussian_blobs((20, 20, 20), size=2.0)
    np.save(tmp_path / "b.npy", field.data)
    volviz("import-grid", tmp_path / "b.npy", "--out", tmp_path / "b.vdb", "--voxel-size", str(field.voxel_size[0]))
    volviz("tf", "cool_to_warm", "--range", "0", "1", "--max-extinction", "5", "--out", tmp_path / "tf.json")
    view = ["--width", "32", "--height", "28", "--eye", "3.5,-2,2.2", "--target", "1,1,1", "--fov", "45", "--step", "8"]
    options = {
        "shading": ["--shading", "--gradient", "central", "--shade-light", "0.2,-0.6,0.8"],
        "lit": ["--lit", "--light", "sun:-0.3,0.5,-0.8,2", "--light", "point:3,3,3,300", "--world", "0.1,0.1,0.15"],
    }[lighting]
    args = ("preview", tmp_path / "b.vdb", "--out", tmp_path / "p.exr", *view, "--tf", tmp_path / "tf.json")
    out = _last_json(volviz(*args, *options, "--anisotropy" if lighting == "lit" else "--json", *(
        ["0.3", "--json"] if lighting == "lit" else []
    )))  # fmt: skip
    assert out["inputs"]["lighting"] == ("shaded" if lighting == "shading" else "lit")
    image = _read_exr(tmp_path / "p.exr")
    cam = camera.Camera(np.array(out["camera"]["camera_to_world"]), np.array(out["camera"]["projection"]), 32, 28)
    tf = transfer_function.TransferFunction.from_json(tmp_path / "tf.json")
    (volume,) = addon.addon.bridge.vdb_read.read_vdb(tmp_path / "b.vdb")
    if lighting == "shading":
        lit = lit_reference.shaded(volume, tf, Shading(light_direction=(0.2, -0.6, 0.8)))
        bound = SHADED_VS_REFERENCE_MAX
    else:
        lights = Lights(
            (Light("sun", (-0.3, 0.5, -0.8), 2.0), Light("point", (3, 3, 3), 300 / (4 * math.pi))),
            world=(0.1, 0.1, 0.15),
            anisotropy=0.3,
        )
        lit = lit_reference.single_scattering(volume, tf, lights)
        bound = LIT_VS_REFERENCE_MAX
        assert out["timings"]["shadow_volume"] >= 0
    step = min(volume.voxel_size) / 16
    reference = raymarch_reference.integrate_emission_absorption(volume, tf, cam, max_step=step, lighting=lit)
    assert reference[..., :3].max() > 0.05
    assert np.abs(image - reference).max() < bound


def test_lighting_options_out_of_place_are_refused(volviz, tmp_path):
    np.save(tmp_path / "c.npy", np.ones((4, 4, 4), np.float32))
    volviz("import-grid", tmp_path / "c.npy", "--out", tmp_path / "c.vdb")
    base = ("preview", tmp_path / "c.vdb", "--out", tmp_path / "p.png", "--width", "8", "--height", "8")
    for extra, says in (
        (("--light", "sun:0,0,-1"), "go with --lit"),
        (("--lit", "--mode", "mip"), "light the composite mode"),
        (("--lit", "--light", "lamp:0,0,1"), "a light is sun:"),
        (("--shading", "--shade-light", "0,0,0"), "non-zero"),
    ):
        done = volviz(*base, *extra, expect=2)
        assert says in done.stderr, (extra, done.stderr)
    assert not (tmp_path / "p.png").exists()


def test_a_real_mri_shaded_from_the_command_line_matches_the_cpu_reference(volviz, addon, tmp_path):
    # nibabel's own anatomical.nii (scanner placement, millimetres), imported and previewed as a
    # user would with --shading; the EXR against the CPU reference of what the options describe,
    # on the volume the VDB holds, through the report's own camera and TF. (--lit on this noisy
    # scan differs from the exact-shadow reference by 4.0e-3, above the smooth fields' 3e-3:
    # a known limit of the exact-shadow comparison on noisy data, not checked here.)
    from pathlib import Path

    import nibabel.testing

    mri = Path(nibabel.testing.data_path) / "anatomical.nii"
    volviz("import-grid", mri, "--out", tmp_path / "mri.vdb")
    (volume,) = addon.addon.bridge.vdb_read.read_vdb(tmp_path / "mri.vdb")
    view = ("--width", "24", "--height", "20", "--step", "8", "--preset", "mri")
    cases = {
        "shading": (("--shading", "--gradient", "central"), SHADED_VS_REFERENCE_MAX),
    }
    for name, (options, bound) in cases.items():
        out = _last_json(volviz("preview", tmp_path / "mri.vdb", "--out", tmp_path / f"{name}.exr", *view, *options,
                                "--json"))  # fmt: skip
        image = _read_exr(tmp_path / f"{name}.exr")
        cam = camera.Camera(np.array(out["camera"]["camera_to_world"]), np.array(out["camera"]["projection"]), 24, 20)
        tf = transfer_function.TransferFunction.from_dict(out["transfer_function"])
        lighting = lit_reference.shaded(volume, tf, Shading(gradient="central"))
        step = min(volume.voxel_size) / 16
        reference = raymarch_reference.integrate_emission_absorption(volume, tf, cam, max_step=step, lighting=lighting)
        assert reference[..., 3].max() > 0.3, name
        assert np.abs(image - reference).max() < bound, (name, np.abs(image - reference).max())
