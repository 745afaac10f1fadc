"""The GPU ray-marcher: shader variants, volume textures, and one draw call
used by both the viewport draw handler and offscreen renders.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from ..core.camera import Camera
from ..core.empty_space import BRICK, brick_value_ranges, occupancy, skip_distances
from ..core.errors import VolVizError
from ..core.label_maps import LabelTable
from ..core.lighting import GRADIENT_FULL_SPAN, MAX_LIGHTS, gradient_method
from ..core.preintegration import TABLE_SIZE as PREINT_SIZE
from ..core.preintegration import preintegration_table
from ..core.preview_settings import MAX_CLIP_PLANES, MAX_ISOSURFACES, PreviewSettings
from ..core.sparse_volume import SparseVolume
from ..core.stereo import eyes
from ..core.texture_precision import PRECISIONS, Encoding, check_usable, encoding_for
from ..core.transfer_function import LUT_SIZE, TransferFunction
from ..core.volume import Volume
from .ray_proxy import cube_batch, gpu_matrix, proxy_shader_info, texture_planes
from .shader_library import compiled, float_texture, source
from .uniform_block import Member, UniformBlock

# Per-draw parameters in one uniform block (the shader's ``params``).
RAYMARCH_PARAMS = UniformBlock(
    "RaymarchParams",
    (
        Member("ndc_to_tex", "mat4"),
        Member("tex_to_world", "mat4"),
        Member("value_step", "vec4", comment="TF offset, TF scale, step (world), early-termination threshold"),
        Member("mode_params", "vec4", comment="iso value, jitter seed, smallest voxel edge (world), sparse background"),
        Member("bricks", "vec4", comment="voxels / BRICK along x, y, z (empty-space skipping), weight of next_tex"),
        Member("shade", "vec4", comment="shaded: ambient, diffuse, specular, shininess"),
        Member("light_dir", "vec4", comment="shaded: world direction to the light; w the gradient texture scale"),
        Member("world", "vec4", comment="lit: the world's radiance (rgb), the HG anisotropy g"),
        Member("light", "vec4", MAX_LIGHTS, "lit: a sun's travel direction or a point's position (world); w 1 point"),
        Member("light_rgb", "vec4", MAX_LIGHTS, "lit: a sun's irradiance, a point's intensity (W/sr), linear RGB"),
        Member("iso", "vec4", MAX_ISOSURFACES, "several isosurfaces: x the value (as the texture holds it)"),
        Member("iso_rgba", "vec4", MAX_ISOSURFACES, "their colours and opacities"),
        Member("clip", "vec4", MAX_CLIP_PLANES, "texture-space planes, n.p + d >= 0 kept"),
    ),
)


def _has(defines, name: str) -> bool:
    return any(key == name for key, _ in defines)


def shader_for(defines: tuple[tuple[str, str], ...]):
    """The compiled ray-march shader for one variant (compiled on first use, cached)."""
    return compiled("raymarch", defines, lambda: _raymarch_info(defines))


def _raymarch_info(defines: tuple[tuple[str, str], ...]):
    info = proxy_shader_info("raymarch")
    info.typedef_source(RAYMARCH_PARAMS.glsl())
    info.uniform_buf(0, "RaymarchParams", "params")
    info.sampler(0, "FLOAT_3D", "volume_tex")
    info.sampler(1, "FLOAT_1D", "tf_lut")
    if _has(defines, "INTERPOLATE_STEPS"):
        info.sampler(6, "FLOAT_3D", "next_tex")
    if _has(defines, "EMPTY_SKIP"):
        info.sampler(2, "FLOAT_3D", "occupancy_tex")
    if _has(defines, "RANGE_SKIP"):
        info.sampler(12, "FLOAT_3D", "range_tex")
    if _has(defines, "HOLES"):
        info.sampler(13, "FLOAT_3D", "inside_tex")
    if _has(defines, "SPARSE"):
        info.sampler(11, "FLOAT_3D", "brick_index_tex")
        info.define("BRICK", str(BRICK))
    if _has(defines, "DEPTH_TEXTURE"):
        info.sampler(3, "FLOAT_2D", "depth_tex")
    if _has(defines, "PRE_CLASSIFICATION"):
        info.sampler(4, "FLOAT_3D", "classified_tex")
    if _has(defines, "PRE_INTEGRATION"):
        info.sampler(5, "FLOAT_2D", "preint_tex")
        info.define("PREINT_SIZE", str(PREINT_SIZE))
    if _has(defines, "GRADIENT_TEXTURE"):
        info.sampler(7, "FLOAT_3D", "gradient_tex")
    if any(key == "LIT_LIGHTS" for key, _ in defines):
        info.sampler(8, "FLOAT_3D", "shadow_tex")
        if _has(defines, "AMBIENT"):
            info.sampler(9, "FLOAT_3D", "ambient_pos_tex")
            info.sampler(10, "FLOAT_3D", "ambient_neg_tex")
        info.define("GRADIENT_FULL_SPAN", repr(GRADIENT_FULL_SPAN))
    if _has(defines, "SHADED"):
        info.define("GRADIENT_FULL_SPAN", repr(GRADIENT_FULL_SPAN))
    if _has(defines, "MODE_ISO") or _has(defines, "MODE_DVT"):
        info.depth_write("ANY")
    for name, value in defines:
        info.define(name, value)
    info.fragment_source(source("transfer_function_lib.glsl") + source("ray_lib.glsl") + source("raymarch_frag.glsl"))
    return info


def variant_defines(
    settings: PreviewSettings,
    tf: TransferFunction,
    depth: bool = False,
    blend: bool = False,
    sparse: bool = False,
    holes: bool = False,
) -> tuple:
    """The shader variant for these settings, this TF (log scale is compiled in; a label
    map's table makes the LABELS variant), a depth texture, a blend of two time steps, a
    sparse volume's brick atlas, and a field with holes (its inside mask: every mode
    interpolates within it, the composite when post-classified without pre-integration)."""
    extra = (("LOG_SCALE", "1"),) if tf.log_scale else ()
    classified_first = settings.mode == "composite" and (settings.pre_integration or settings.pre_classification)
    if holes and not classified_first and not blend and not isinstance(tf, LabelTable):
        extra += (("HOLES", "1"),)
    if sparse:
        check_sparse_drawable(settings, tf, blend)
        extra += (("SPARSE", "1"),)
    if isinstance(tf, LabelTable):
        if settings.shaded is not None or settings.lit is not None:
            raise VolVizError("a label map is drawn unlit (its IDs have no gradient, nor a TF to shadow)")
        extra += (("LABELS", "1"),)
    if depth:
        extra += (("DEPTH_TEXTURE", "1"),)
    if blend:
        extra += (("INTERPOLATE_STEPS", "1"),)
    return settings.defines + extra


def check_sparse_drawable(settings: PreviewSettings, tf: TransferFunction, blend: bool = False) -> None:
    """Refuse what the brick atlas cannot draw: effects that read a dense copy of the volume
    (pre-classification, a gradient texture, the lit preview's shadow volume), label maps and
    blends of two time steps."""
    needs_dense = [
        (settings.mode == "composite" and settings.pre_classification and not settings.pre_integration,
         "pre-classification"),
        (settings.shaded is not None and settings.shaded.gradient == "texture", "a gradient texture"),
        (settings.lit is not None, "the lit preview (its shadow volume)"),
        (isinstance(tf, LabelTable), "a label map"),
        (blend, "blending two time steps"),
    ]  # fmt: skip
    refused = [what for cond, what in needs_dense if cond]
    if refused:
        raise VolVizError(
            f"a sparse volume (drawn from its stored bricks) cannot show {', '.join(refused)}: "
            "turn it off, or read a dense copy that fits"
        )


def _texture_3d(array: np.ndarray, texture_format: str = "R32F"):
    """3D texture of an [i, j, k] array, axes reversed: texel (s, t, r) holds
    array[r, t, s], so the array's own (C) order is GL's and uploads without a
    transposing copy (which costs more than the upload itself). Shaders sample at p.zyx.
    ``texture_format``: R32F, or a compact one of ``core.texture_precision`` (the array
    then holds the stored, normalised values)."""
    return float_texture(array.shape[::-1], texture_format, array)


def upload_lut_texture(tf: TransferFunction):
    """1D RGBA32F texture: colour in RGB, extinction sigma (1/m) in A (a label map's: one
    texel per ID)."""
    if isinstance(tf, LabelTable):
        return float_texture(tf.size, "RGBA32F", tf.lut())
    return float_texture(LUT_SIZE, "RGBA32F", tf.lut(LUT_SIZE))


@dataclass
class VolumeResources:
    """The GPU-side copy of one volume and its TF (textures made on demand)."""

    volume: Volume
    tf: TransferFunction
    volume_tex: object
    lut_tex: object
    brick_ranges: tuple = field(default=None, repr=False)
    _occupancy_tex: object = field(default=None, repr=False)
    _occupancy_key: tuple = field(default=None, repr=False)
    _range_tex: object = field(default=None, repr=False)
    _classified_tex: object = field(default=None, repr=False)
    _preint: tuple = field(default=None, repr=False)
    _gradient: tuple = field(default=None, repr=False)  # (texture, scale)
    _shadow: tuple = field(default=None, repr=False)  # (key, texture)
    shadow_computations: int = 0  # how often the shadow volume was computed (tests, study)
    # A blend of two time steps: the next step's texture and volume, and its weight w
    # (the shader samples (1 - w) this + w next).
    next_tex: object = field(default=None, repr=False)
    next_volume: Volume | None = field(default=None, repr=False)
    blend: float = 0.0
    # How the texture stores the values (core.texture_precision): value = lo + span * stored.
    precision: str = "float32"
    encoding: Encoding = field(default_factory=Encoding)
    # A field with holes (``Volume.has_holes``): 1 where it is defined, 0 elsewhere.
    inside_tex: object = field(default=None, repr=False)
    # A sparse volume: volume_tex is its brick atlas and this each brick's slot in it.
    brick_index_tex: object = field(default=None, repr=False)
    volume_tex_bytes: int = 0  # of a sparse volume: its atlas and index

    @classmethod
    def create(cls, volume: Volume, tf: TransferFunction, precision: str = "float32") -> VolumeResources:
        check_usable(precision, getattr(tf, "log_scale", False), isinstance(tf, LabelTable))
        inside = _texture_3d(volume.active.astype(np.float32), "R16F") if volume.has_holes else None
        if precision == "float32":
            return cls(volume, tf, _texture_3d(volume.data), upload_lut_texture(tf), inside_tex=inside)
        encoding = encoding_for(volume.data, precision)
        texture = _texture_3d(encoding.stored(volume.data), PRECISIONS[precision].texture_format)
        return cls(
            volume, tf, texture, upload_lut_texture(tf), precision=precision, encoding=encoding, inside_tex=inside
        )

    @classmethod
    def create_sparse(cls, volume: SparseVolume, tf: TransferFunction, max_side: int | None = None) -> VolumeResources:
        """A sparse volume on the GPU: the atlas of its stored bricks and their index (float32;
        ``max_side``: the 3D texture limit, the GPU's own by default)."""
        from .volume_fit import texture_limit

        check_usable("float32", getattr(tf, "log_scale", False), isinstance(tf, LabelTable))
        atlas = volume.atlas(texture_limit() if max_side is None else max_side)
        index = volume.index_grid()
        return cls(
            volume,
            tf,
            _texture_3d(atlas),
            upload_lut_texture(tf),
            brick_ranges=volume.value_ranges(),
            brick_index_tex=_texture_3d(index),
            volume_tex_bytes=int(atlas.nbytes + index.nbytes),
        )

    @property
    def sparse(self) -> bool:
        return self.brick_index_tex is not None

    @property
    def shader_normalisation(self) -> tuple[float, float]:
        """The TF's (offset, scale) for the values the texture holds."""
        return self.encoding.normalisation(*self.tf.normalisation)

    def stored_value(self, value: float) -> float:
        """A value (a threshold) as the texture holds it."""
        return (float(value) - self.encoding.lo) / self.encoding.span

    def blended_with(self, other: VolumeResources, w: float) -> VolumeResources:
        """A view of this step and ``other`` (the same grid) blended with weight ``w`` of
        ``other``: their textures shared, nothing uploaded but the LUT. Its brick ranges
        bound both steps', so the blend's (between them) are inside."""
        if not self.volume.same_grid(other.volume):
            raise ValueError("blending time steps needs the same grid")
        if (self.precision, self.encoding) != (other.precision, other.encoding):
            raise ValueError("blending time steps needs the same texture encoding")
        ranges = None
        if self.brick_ranges is not None and other.brick_ranges is not None:
            ranges = (
                np.minimum(self.brick_ranges[0], other.brick_ranges[0]),
                np.maximum(self.brick_ranges[1], other.brick_ranges[1]),
            )
        return VolumeResources(
            self.volume,
            self.tf,
            self.volume_tex,
            upload_lut_texture(self.tf),
            brick_ranges=ranges,
            next_tex=other.volume_tex,
            next_volume=other.volume,
            blend=float(w),
            precision=self.precision,
            encoding=self.encoding,
        )

    def _values(self) -> np.ndarray:
        """The voxel values drawn: this step's, or the blend of two."""
        if self.next_volume is None:
            return self.volume.data
        return self.volume.blended(self.next_volume, self.blend)

    def set_transfer_function(self, tf: TransferFunction) -> None:
        self.tf = tf
        self.lut_tex = upload_lut_texture(tf)
        self._occupancy_key = None
        self._classified_tex = None
        self._preint = None
        self._shadow = None

    def preintegration_texture(self, ds: float):
        """The pre-integrated table of the current TF for steps of ``ds`` metres (cached)."""
        if self._preint is None or self._preint[0] != ds:
            table = preintegration_table(self.tf, ds).transpose(1, 0, 2)  # x = front value fastest
            self._preint = (ds, float_texture((PREINT_SIZE, PREINT_SIZE), "RGBA32F", table))
        return self._preint[1]

    def gradient_texture(self):
        """RGBA16F 3D texture of the gradient of the stored values with respect to texture
        coordinates (central differences on the voxels, one-sided at the faces; df/dq =
        n df/di), divided by its largest magnitude (``gradient_scale``) so half floats hold
        any field; axes reversed as in ``_texture_3d``. Computed once per volume."""
        if self._gradient is None:
            values = self._values().astype(np.float32, copy=False) / np.float32(self.encoding.span)
            rgba = np.zeros((*values.shape, 4), dtype=np.float32)
            for axis, n in enumerate(values.shape):
                if n > 1:
                    rgba[..., axis] = np.gradient(values, axis=axis) * n
            scale = float(np.sqrt((rgba[..., :3] ** 2).sum(axis=-1)).max())
            if scale > 0:
                rgba[..., :3] /= scale
            self._gradient = (float_texture(self.volume.shape[::-1], "RGBA16F", rgba), scale)
        return self._gradient[0]

    @property
    def gradient_scale(self) -> float:
        """What the gradient texture's values are multiplied by (its largest magnitude)."""
        self.gradient_texture()
        return self._gradient[1]

    def shadow_texture(self, tex_to_world: np.ndarray, settings: PreviewSettings):
        """The lit preview's transmittance volume towards its lights (see ``shadow_textures``)."""
        return self.shadow_textures(tex_to_world, settings)[0]

    def shadow_textures(self, tex_to_world: np.ndarray, settings: PreviewSettings) -> tuple:
        """The lit preview's transmittance volumes (shadow, ambient_pos, ambient_neg) for these
        lights, this placement, TF and clip (``shadow_volume.compute_shadow_volume``),
        recomputed only when one changes."""
        from .shadow_volume import compute_shadow_volume

        key = (settings.lit, np.asarray(tex_to_world, dtype=np.float64).tobytes(), settings.clip_planes)
        if self._shadow is None or self._shadow[0] != key:
            textures = compute_shadow_volume(
                self.volume_tex,
                self.lut_tex,
                self.volume.shape,
                np.asarray(tex_to_world, dtype=np.float64),
                settings.lit,
                self.shader_normalisation,
                texture_planes(settings.clip_planes, tex_to_world),
                getattr(self.tf, "log_scale", False),
            )
            self._shadow = (key, textures)
            self.shadow_computations += 1
        return self._shadow[1]

    def clear_shadow(self) -> None:
        """Forget the shadow volume (the next lit draw computes it again)."""
        self._shadow = None

    def classified_texture(self):
        """RGBA32F 3D texture of each voxel's TF colour and extinction (pre-classification),
        axes reversed as in ``_texture_3d``."""
        if self._classified_tex is None:
            color, sigma = self.tf.classify(self._values())
            rgba = np.concatenate([color, sigma[..., None]], axis=-1)  # k fastest, RGBA per texel
            self._classified_tex = float_texture(self.volume.shape[::-1], "RGBA32F", rgba)
        return self._classified_tex

    def range_texture(self):
        """RG32F per brick: the (min, max) its samples can read (``brick_value_ranges``), as the
        texture holds values, for MIP and MinIP to pass over the bricks that cannot change
        them. Made once per volume."""
        if self._range_tex is None:
            if self.brick_ranges is None:
                self.brick_ranges = brick_value_ranges(self._values())
            ranges = (np.stack(self.brick_ranges, axis=-1).astype(np.float64) - self.encoding.lo) / self.encoding.span
            if self.precision != "float32":
                # A compact texture rounds each value to its format (8 bits: 1/255 of the range
                # at most, 16 bits less): widen by that, so a brick is never passed over wrongly.
                ranges += np.array([-1.0, 1.0]) / 255.0
            self._range_tex = float_texture(ranges.shape[:3][::-1], "RG32F", ranges)
        return self._range_tex

    def occupancy_texture(self, settings: PreviewSettings):
        """Per brick, its skip distance (``skip_distances``) to the bricks that may contribute:
        visible under the TF (composite) or reaching the threshold (first-hit modes). Brick
        value ranges are computed once per volume."""
        if self.brick_ranges is None:
            self.brick_ranges = brick_value_ranges(self._values())
        key = ("iso", settings.iso_value) if settings.mode in ("iso", "dvt") else ("tf",)
        if self._occupancy_key != key:
            if key[0] == "iso":
                grid = (self.brick_ranges[1] >= settings.iso_value).astype(np.float32)
            else:
                grid = occupancy(*self.brick_ranges, self.tf)
            self._occupancy_tex, self._occupancy_key = _texture_3d(skip_distances(grid)), key
        return self._occupancy_tex


def _params(resources: VolumeResources, mvp, tex_to_world, settings: PreviewSettings, seed: int) -> np.ndarray:
    """The values of ``RAYMARCH_PARAMS`` for one draw: (floats,) float32."""
    params = RAYMARCH_PARAMS.zeros()

    def member(name: str) -> np.ndarray:
        return RAYMARCH_PARAMS.member(params, name)

    # GLSL matrices are column-major: the transpose's rows are the columns.
    member("ndc_to_tex")[:] = np.linalg.inv(mvp).T.ravel()
    member("tex_to_world")[:] = tex_to_world.T.ravel()
    offset, scale = resources.shader_normalisation
    member("value_step")[:] = (offset, scale, settings.step_length(resources.volume), settings.early_termination)
    iso = resources.stored_value(settings.iso_value)
    background = resources.stored_value(resources.volume.background) if resources.sparse else 0.0
    member("mode_params")[:] = (iso, float(seed), min(resources.volume.voxel_size), background)
    member("bricks")[:] = (*(np.asarray(resources.volume.shape) / BRICK), resources.blend)
    shaded, lit = settings.shaded, settings.lit
    if shaded is not None:
        member("shade")[:] = (shaded.ambient, shaded.diffuse, shaded.specular, shaded.shininess)
        scale = resources.gradient_scale if shaded.gradient == "texture" else 0.0
        member("light_dir")[:] = (*(shaded.light_direction or (0.0, 0.0, 1.0)), scale)
    if lit is not None:
        member("world")[:] = (*lit.world, lit.anisotropy)
        for k, light in enumerate(lit.lights):
            member("light")[k] = (*light.vector, 1.0 if light.kind == "point" else 0.0)
            member("light_rgb")[k, :3] = light.radiant
    for k, (value, rgb, opacity) in enumerate(settings.isosurfaces):
        member("iso")[k, 0] = resources.stored_value(value)
        member("iso_rgba")[k] = (*rgb, opacity)
    member("clip")[:] = texture_planes(settings.clip_planes, tex_to_world, MAX_CLIP_PLANES)
    return params


def draw_volume(
    resources: VolumeResources,
    object_to_world: np.ndarray,
    view: np.ndarray,
    projection: np.ndarray,
    settings: PreviewSettings,
    depth_texture=None,
    seed: int = 0,
) -> None:
    """Draw one volume into the bound framebuffer (premultiplied RGBA).

    object_to_world : (4, 4) the Blender object's matrix (identity offscreen);
    view, projection : (4, 4) OpenGL camera matrices. All products are
    formed in float64 here and sent once, so the shader only sees matrices
    of moderate size even far from the world origin.
    depth_texture : the scene's depth (a FLOAT_2D texture of NDC depth in [0, 1])
    where opaque geometry ends the rays, or None.
    """
    import gpu

    tex_to_world = np.asarray(object_to_world, dtype=np.float64) @ resources.volume.unit_box_to_world()
    mvp = np.asarray(projection) @ np.asarray(view) @ tex_to_world
    if settings.shaded is not None and settings.shaded.gradient == "auto":
        # A sparse volume has no dense copy to take a gradient texture of: central differences.
        method = "central" if resources.sparse else gradient_method("auto", resources.volume.data.size)
        settings = replace(settings, shaded=replace(settings.shaded, gradient=method))
    defines = variant_defines(
        settings,
        resources.tf,
        depth_texture is not None,
        resources.next_tex is not None,
        resources.sparse,
        resources.inside_tex is not None,
    )
    shader = shader_for(defines)
    batch = cube_batch(shader)
    # Every texture first: the shadow volume's compute pass binds a shader of its own.
    samplers = {"volume_tex": resources.volume_tex, "tf_lut": resources.lut_tex}
    if resources.next_tex is not None:
        samplers["next_tex"] = resources.next_tex
    if resources.sparse:
        samplers["brick_index_tex"] = resources.brick_index_tex
    if _has(defines, "HOLES"):
        samplers["inside_tex"] = resources.inside_tex
    if _has(defines, "EMPTY_SKIP"):
        samplers["occupancy_tex"] = resources.occupancy_texture(settings)
    if _has(defines, "RANGE_SKIP"):
        samplers["range_tex"] = resources.range_texture()
    if depth_texture is not None:
        samplers["depth_tex"] = depth_texture
    if _has(defines, "PRE_CLASSIFICATION"):
        samplers["classified_tex"] = resources.classified_texture()
    if _has(defines, "PRE_INTEGRATION"):
        samplers["preint_tex"] = resources.preintegration_texture(settings.step_length(resources.volume))
    if _has(defines, "GRADIENT_TEXTURE"):
        samplers["gradient_tex"] = resources.gradient_texture()
    if settings.lit is not None:
        shadow, ambient_pos, ambient_neg = resources.shadow_textures(tex_to_world, settings)
        samplers["shadow_tex"] = shadow
        if ambient_pos is not None:
            samplers["ambient_pos_tex"], samplers["ambient_neg_tex"] = ambient_pos, ambient_neg
    params = _params(resources, mvp, tex_to_world, settings, seed)
    ubo = gpu.types.GPUUniformBuf(gpu.types.Buffer("FLOAT", params.size, params))
    shader.bind()
    shader.uniform_float("model_view_projection", gpu_matrix(mvp))
    shader.uniform_block("params", ubo)
    for name, texture in samplers.items():
        shader.uniform_sampler(name, texture)
    # Back faces only: every pixel the box covers gets exactly one fragment,
    # also with the camera inside the box. A mirroring transform flips winding.
    mirrored = np.linalg.det(tex_to_world[:3, :3]) < 0
    gpu.state.face_culling_set("BACK" if mirrored else "FRONT")
    batch.draw(shader)
    gpu.state.face_culling_set("NONE")


def draw_volumes(items, view: np.ndarray, projection: np.ndarray, depth_texture=None, seed: int = 0) -> None:
    """Draw several (resources, object_to_world, settings) back to front with premultiplied blending;
    overlapping composites blended sample by sample in one pass (``overlap.groups``).

    The one drawing path of the viewport handler and of offscreen renders.
    """
    import gpu

    from .overlap import draw_group, groups, union_box_to_world

    eye = np.linalg.inv(view)[:3, 3]

    def distance(group):
        if len(group) > 1:
            centre = (union_box_to_world(group) @ (0.5, 0.5, 0.5, 1.0))[:3]
        else:
            resources, object_to_world, _ = group[0]
            centre = (object_to_world @ resources.volume.unit_box_to_world() @ (0.5, 0.5, 0.5, 1.0))[:3]
        return -np.linalg.norm(centre - eye)

    for group in sorted(groups(items), key=distance):
        if len(group) > 1:
            gpu.state.blend_set("ALPHA_PREMULT")
            gpu.state.depth_test_set("NONE")
            gpu.state.depth_mask_set(False)
            draw_group(group, view, projection, depth_texture)
            continue
        resources, object_to_world, settings = group[0]
        first_hit = settings.mode in ("iso", "dvt")
        opaque = first_hit and not settings.isosurfaces  # several surfaces may be see-through
        gpu.state.blend_set("NONE" if opaque else "ADDITIVE_PREMULT" if settings.additive else "ALPHA_PREMULT")
        gpu.state.depth_test_set("LESS_EQUAL" if first_hit else "NONE")
        gpu.state.depth_mask_set(first_hit)
        draw_volume(resources, object_to_world, view, projection, settings, depth_texture, seed)
    gpu.state.blend_set("NONE")
    gpu.state.depth_test_set("NONE")
    gpu.state.depth_mask_set(False)


def depth_texture_from(depth: np.ndarray):
    """A FLOAT_2D texture of a (height, width) depth image (row 0 at the bottom, GL order)."""
    h, w = depth.shape
    return float_texture((w, h), "R32F", depth)


def offscreen_layers(camera: Camera, draw) -> tuple[np.ndarray, np.ndarray]:
    """Run ``draw(view, projection)`` into a float offscreen of the camera's size:
    ((height, width, 4) float32 premultiplied RGBA over black, (height, width) float32
    depth buffer in [0, 1], 1 where nothing wrote depth), row 0 at the top."""
    import gpu

    w, h = camera.width, camera.height
    offscreen = gpu.types.GPUOffScreen(w, h, format="RGBA32F")
    try:
        with offscreen.bind():
            framebuffer = gpu.state.active_framebuffer_get()
            framebuffer.clear(color=(0.0, 0.0, 0.0, 0.0), depth=1.0)
            draw(camera.view_matrix, camera.projection)
            pixels = framebuffer.read_color(0, 0, w, h, 4, 0, "FLOAT")
            depth = framebuffer.read_depth(0, 0, w, h)
        pixels.dimensions = w * h * 4
        depth.dimensions = w * h
        image = np.array(pixels, dtype=np.float32).reshape(h, w, 4)
        depth = np.array(depth, dtype=np.float32).reshape(h, w)
    finally:
        offscreen.free()
    return np.ascontiguousarray(image[::-1]), np.ascontiguousarray(depth[::-1])


def offscreen_image(camera: Camera, draw) -> np.ndarray:
    """The colour of ``offscreen_layers``."""
    return offscreen_layers(camera, draw)[0]


def render_items(items, camera: Camera, scene_depth: np.ndarray | None = None, seed: int = 0) -> np.ndarray:
    """Offscreen image of several (resources, object_to_world, settings) through ``camera``
    (see ``offscreen_image``).

    scene_depth : optional (height, width) NDC depth in [0, 1] of opaque geometry
    (row 0 at the top, like the image); rays stop there.
    """
    depth_tex = None if scene_depth is None else depth_texture_from(np.asarray(scene_depth)[::-1])
    return offscreen_image(camera, lambda view, projection: draw_volumes(items, view, projection, depth_tex, seed))


def render_offscreen(
    resources: VolumeResources,
    camera: Camera,
    settings: PreviewSettings,
    object_to_world: np.ndarray | None = None,
    scene_depth: np.ndarray | None = None,
    seed: int = 0,
) -> np.ndarray:
    """Preview image of one volume (see ``render_items``)."""
    if object_to_world is None:
        object_to_world = np.eye(4)
    return render_items([(resources, np.asarray(object_to_world), settings)], camera, scene_depth, seed)


def render_stereo(items, camera: Camera, interocular: float = 0.065, **kw) -> tuple[np.ndarray, np.ndarray]:
    """(left, right) images for a parallel stereo pair: the camera moved by half the
    interocular distance (world units) along its own x axis each way."""
    left, right = eyes(camera, interocular)
    return render_items(items, left, **kw), render_items(items, right, **kw)
