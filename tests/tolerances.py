"""Every test tolerance in one place, each with the reason for its size.

Fix the code, never loosen these to get green.
"""

# Preview vs the analytic slab c (1 - exp(-sigma L)): the promised bound. The
# shader works in float32 and stops rays at transmittance 1e-4 (early ray
# termination), both far below it.
ANALYTIC_SLAB_ABS = 1e-3

# CPU reference integrator vs the analytic slab: float64 and an exact
# per-piece integral for constant media, so only rounding remains.
REFERENCE_SLAB_ABS = 1e-9

# GPU preview vs the CPU reference on a smooth field at the same step: the
# GPU marches fixed steps with a shortened last one, the reference cuts each
# ray into equal pieces at 1/8 voxel; both are second-order accurate, and
# float32 texture sampling adds ~1e-6. Measured max difference 2e-4 on the
# demo field; the bound leaves room for other cameras, not for bugs (a
# half-voxel shift gives > 1e-2).
PREVIEW_VS_REFERENCE_MAX = 2e-3
PREVIEW_VS_REFERENCE_RMSE = 2e-4

# Registration: a single voxel's image centroid vs the projected world point
# (pixels); a half-voxel convention error moves it by > 2 px in the test scene.
REGISTRATION_PX = 1.0

# Camera: pixel coordinates of a projected point vs the ray through it.
CAMERA_PX = 1e-9

# VDB round trip: float32 values are stored exactly; the transform through
# openvdb's double-precision maps.
VDB_VALUE_ABS = 0.0
VDB_AFFINE_ABS = 1e-12

# Demo, Cycles vs Mitsuba on the same single-scattering scene: the two
# renders differ by Monte Carlo noise only, so their RMSE is close to the
# seed-to-seed RMSE of Mitsuba alone (measured 1.05x at 256^2, 64 spp).
# A wrong density or half-voxel shift gave 3.9x.
CYCLES_VS_MITSUBA_NOISE_RATIO = 1.6
# Their means differ by at most this many standard errors of a difference of
# two image means (standard error estimated from the seed-to-seed RMSE).
CYCLES_VS_MITSUBA_MEAN_SIGMAS = 5.0

# Cycles' evaluation of the TF node chain (baked, float32 shader math and
# bake-time UV interpolation) vs the core TF in float64. Measured max 4.4e-5
# on the ramp path. A texel-centre mistake on the LUT path (half a texel)
# gives slope / 512 ~ 5e-3; a wrong range or log mapping far more.
NODE_TREE_ABS = 1e-4
# Bake UV precision (fraction of the plane's width) at which Cycles
# evaluates a pixel: measured offsets ~2e-5.
BAKE_UV_PRECISION = 1e-4
# Mitsuba vs the exact transmittance of a homogeneous block, in binomial
# standard errors of the block mean (delta tracking gives 0/1 samples).
MITSUBA_STDERR_SIGMAS = 5.0

# Grid readers: world position of a marked voxel vs where the test put it
# (the file's world units). The tests' geometry is exactly representable in
# every format's storage (float32 NIfTI sform, decimal text in NRRD, VTK XML
# and DICOM DS), so only float64 rounding of the affine products remains
# (measured 0); a half-voxel or axis-order bug moves the point by >= 0.25.
READER_WORLD_ABS = 1e-9

# MIP / MinIP / average of a linear field through a linear grey TF: float32
# texture values and LUT interpolation only.
PROJECTION_ABS = 1e-5
# Isosurface of a sphere's signed-distance field: the hit lies on the sphere
# within this many voxels (the promised bound: a tenth of a voxel).
ISO_SURFACE_VOXELS = 0.1
# Shaded normal vs the sphere's analytic normal at the hit (central
# differences of the trilinear field one texel apart).
ISO_NORMAL_DEGREES = 1.0  # measured 0.2 degrees

# Pre-integrated composite vs the fine-step reference on a field linear along
# the ray (the table is then exact up to its 256^2 resolution and 256
# substeps); the midpoint rule at the same step misses the thin band by far more.
PREINTEGRATION_ABS = 2e-2

# Dr.Jit reference (float32, Mitsuba's rays, exact TF) vs the numpy reference
# (float64, its own rays) at the same 1/32-voxel pieces: measured 2e-5.
EA_REFERENCES_ABS = 1e-4
# A feature-band TF rises across one table cell (1/255 of the range): both
# references converge at first order there; at 1/128 voxel they differ by
# 4.5e-4 (8x that at 1/32 voxel).
BAND_REFERENCES_ABS = 2e-3
# The preview with pre-integration at 2 samples per voxel vs that reference,
# worst pixel: measured 0.044 (the plain midpoint rule: 0.094). The steep
# band edges are where the 256^2 table's bilinear lookup is least exact.
BAND_PREVIEW_ABS = 0.05

# SPH kernels: the radial integral 4 pi int r^2 W dr by adaptive quadrature
# (scipy quad, piecewise-polynomial integrand split at its breakpoints).
KERNEL_INTEGRAL_ABS = 1e-10

# Total mass on the grid vs the particles' for any mix of h (the promised bound).
# Each particle is normalised over its own footprint, so only the analytic
# normalisation of well-resolved particles (lattice error < 1e-4 by
# construction) and float rounding remain.
SPH_MASS_REL = 1e-3
# One particle, any h and offset: its own deposited mass. Explicitly
# normalised particles are exact to rounding; analytically normalised ones
# carry the kernel's lattice-sum error, below 1e-4 above Kernel.lattice_h.
SPH_PARTICLE_MASS_EXPLICIT = 1e-12
SPH_PARTICLE_MASS_ANALYTIC = 1e-4

# A uniform field on a particle lattice (h = 2 spacings), away from the edges:
# the kernel's lattice sum at h/dp = 2 is within 1e-4 of 1 (cubic); the bound
# is the one promised.
SPH_UNIFORM_INTERIOR_REL = 1e-3
# Shepard normalisation of a constant is that constant: float64 rounding only.
SPH_SHEPARD_CONSTANT_REL = 1e-9

# GPU (float32, atomic adds in any order) vs CPU reference (float64), relative
# to the grid's largest value (the promised bound). Measured ~1.5e-5.
SPH_GPU_VS_CPU_REL = 1e-4
# Shepard-normalised fields N / w divide two deposits by a weight w >= min_weight
# (0.05): d(N/w) <= dN / w + |N/w| dw / w, each term at most SPH_GPU_VS_CPU_REL /
# min_weight relative to the particles' largest value.
SPH_GPU_VS_CPU_SHEPARD_REL = 2 * SPH_GPU_VS_CPU_REL / 0.05

# FE scan conversion: a linear field is reproduced by every linear cell's own
# interpolation; the grid stores float32 (values ~1-5 here: ~5e-7) and Newton
# stops at a residual of 1e-10 of the cell size.
FE_LINEAR_ABS = 2e-6
# Second-order convergence of a smooth field under refinement: the measured
# order must be at least this (trilinear interpolation is second order).
FE_MIN_ORDER = 1.8
# GPU (float32 Newton, tolerance 1e-5 of the cell size) vs the CPU reference
# (float64), relative to the largest value (the promised bound).
FE_GPU_VS_CPU_REL = 1e-5

# A frame of an animated transfer function rendered by Render Animation against the same
# frame rendered still with those values set by hand: the same Cycles scene, seed and
# samples, so the same image up to float summation order across threads.
ANIMATED_FRAME_ABS = 1e-4
# The two keyframes' images differ by far more than that (the check can fail).
ANIMATED_FRAMES_DIFFER = 0.02

# A render-ready scene shows its volume: the mean |difference| between the rendered image
# and the same camera's view of the world alone, inside the volume's projected box (a
# brain or blob covers a good part of it; an empty or missed view gives 0).
VOLUME_SHOWN_MIN_DIFFERENCE = 0.02

# F12 with the VolViz engine against `volviz preview` from the same camera: the same shader,
# volume and TF; the cameras differ only by Blender's float32 storage of the matrix.
ENGINE_VS_PREVIEW_ABS = 1e-6
# The same preview through a camera whose matrix Blender rounded to float32 (a stereo eye's
# matrix, a camera placed from float64 values): the ray-march moves by up to 8e-6 (measured
# 1.6e-6 to 8e-6 on 48 x 36 views of a smooth blob).
CAMERA_ROUNDING_ABS = 2e-5
# The deterministic preview against one Cycles render of the same emission-absorption scene:
# the RMSE is Cycles' per-pixel noise sigma (plus the preview's step error, ~1e-3, far below);
# the same margin as CYCLES_VS_MITSUBA_NOISE_RATIO.
PREVIEW_VS_CYCLES_NOISE_RATIO = 1.6
# Where a clip box cuts a volume in the image: Cycles and EEVEE against the preview, in pixels
# (the promised bound: the cut edge within one pixel).
CUT_EDGE_PX = 1.0
# The isosurface mesh (Blender's Volume to Mesh) against the analytic sphere: its mean vertex
# radius, in voxels; and its Cycles silhouette against the preview's (intersection over
# union; the promised bound).
ISO_MESH_RADIUS_VOXELS = 0.25
ISO_MESH_IOU = 0.95
# Slice planes in Cycles against the preview's slices (8 x 8 rays per pixel, box-averaged):
# the same post-classified colours; what differs is the preview's 256-entry TF table and
# Cycles' sampling of each pixel's footprint at 64 samples.
SLICE_PLANES_RMSE = 0.01

# -- colour maps --------------------------------------------------------------------
# The shipped tables against matplotlib's: stored to 7 decimals.
COLOR_MAP_TABLE_ABS = 1e-6
# A preset's scene-linear points encoded back to sRGB against the map's display colours.
COLOR_MAP_ROUND_TRIP_ABS = 1e-9
# A preview PNG (8-bit sRGB) against the map's colours: the promised bound (rounding is 1/2).
COLOR_MAP_PNG_ABS = 2.0 / 255.0
# The TF editor's ramp and curve against the preview LUT and the Cycles ramps: float32 storage.
TF_EDITOR_ABS = 1e-5
# The preview's pixels against the ramp: its 256-entry LUT, filtered linearly, cuts the corner
# at a stop (slope change / 255 / 4 at most, about 1e-3 for the test's ramp).
TF_EDITOR_LUT_ABS = 2e-3
# A smooth (B-spline) ramp sampled at 256 positions, linear between: the chord error.
TF_EDITOR_SAMPLED_ABS = 2e-3
# A colour map shown in a 32-stop ramp (core.color_ramp_fit), in sRGB: turbo, the worst, is 2.2/255.
TF_EDITOR_FIT_SRGB_ABS = 2.5 / 255.0
# Legend pixels (float) against the TF's sRGB colour at the row's value.
LEGEND_BAR_ABS = 1e-6
# A legend in an 8-bit PNG against the TF's sRGB colour at the row's value: rounding.
LEGEND_PNG_ABS = 1.0 / 255.0
# The bar's colour at a tick's row against the colour at the tick's value: half a row of
# the steepest shipped map's change across a 220-row bar (turbo: about 1.5/255).
LEGEND_TICK_COLOR_ABS = 2.0 / 255.0
# The viewport's textured quad against the legend image: linear filtering at its edge rows.
LEGEND_DRAW_ABS = 1e-4
# A clip plane across the rays: where the preview cuts, recovered from the slab's opacity,
# against the plane equation: half a ray step (the promised bound).
CLIP_PLANE_CUT_STEPS = 0.5
# Each eye of `volviz preview --stereo` against a preview from that eye's own camera (EXR).
STEREO_EYE_ABS = 1e-6
# An 8-bit texture on llvmpipe: its 1/2-level quantisation plus the linear filter's own 8-bit
# arithmetic (the interpolated value is rounded again): measured 1.2 levels on the test's
# 40x36x32 volume, 1.7 at 256^3 (benchmarks/texture_benchmark.py); bound 2.5.
UNORM8_FILTERED_LEVELS = 2.5

# Lighting. The shaded composite vs its CPU reference (the same central
# differences, shading and step, float64): the specular power (32) magnifies float32
# gradient rounding near highlights. Measured 4.6e-4 (headlight) and 2.6e-3 (a light from
# the side, no gradient modulation, the sharper highlights).
SHADED_VS_REFERENCE_MAX = 5e-3
# The lit preview vs the closed form of a sun in a homogeneous slab: the promised bound. What
# remains is the shadow volume's trilinear interpolation of exp(-sigma z / mu) and its clamp
# in the top half voxel (estimated 4e-4 together for the test's slab; measured 2.4e-4 with
# optical depths in the volume, 1.6e-4 when it held exp(-tau)).
LIT_SLAB_ABS = 1e-3
# The lit preview vs its CPU reference (shadows marched exactly from every sample, not
# interpolated in a shadow volume), on a smooth field whose brightest pixel is 0.12:
# measured 4.8e-4 (a sun, a point light and the world); through volviz preview --lit 1.1e-3;
# F12 of the saved lit_preview scene (a rotated volume, a low sun across it) 2.4e-3, the
# shadow volume's trilinear optical depth across the blobs' steep shadow edges (5.4e-3 when
# the volume held exp(-tau)).
LIT_VS_REFERENCE_MAX = 3e-3
# A blob's shadow on a sheet vs the line through its centre along the light: the promised
# one voxel (measured 0.45 voxel for the centroid of the shadow's core).
SHADOW_POSITION_VOXELS = 1.0

# Playback cache in half floats: a half float rounds to nearest with 11 significant bits,
# so each voxel is within 2^-11 of its value (relative) in the normal range (the absolute
# floor below it, 2^-25, is the cache's own HALF_ABSOLUTE_ERROR).
HALF_FLOAT_RELATIVE = 2.0**-11

# Sparse (brick atlas) vs dense draw of one volume: the same two voxels are filtered along
# each axis, only the texture coordinate differs (the atlas's, rounded in float32): measured
# 2.4e-7 composite, 2.9e-6 at a shaded isosurface (its refined hit moves with the rounding)
# on a 90-voxel box. A brick misplaced by one voxel, or its apron missing, gives > 1e-2.
SPARSE_VS_DENSE_ABS = 1e-5

# The same across a box 16x wider (a cloud far from the rest of its VDB): texture positions
# round to ~1e-7 of the box, 1e-4 voxel here, and the samples' values with them.
SPARSE_FAR_VS_DENSE_ABS = 2e-4

# Overlapping volumes in one pass vs the CPU reference of the summed media: the GPU's
# midpoint steps (4 a voxel) against the reference's pieces of 1/8 voxel, both second order,
# and float32 sampling; the same bounds as one volume's preview against its reference, away
# from the boxes' outlines (a grazing ray there moves by 4e-3 in one volume's own pass too).
# Drawn one after another instead, the overlap is off by > 0.1.
OVERLAP_VS_REFERENCE_MAX = 2e-3
OVERLAP_VS_REFERENCE_RMSE = 2e-4

# EEVEE (set up as ``render --engine eevee`` sets it: one-pixel froxels through the volumes'
# depth, 128 slices) against the VolViz engine on the gallery's real files, relative to the
# volume's own contribution (the mean of engine - world over the pixels it shows): EEVEE's
# froxels hold the medium constant per slice, a bias, not noise. Measured -1.0 % on
# nibabel's anatomical.nii; a Linear LUT image (a coarse mipmap) gave +15 %.
EEVEE_VOLUME_BIAS = 0.03
# The same, where a steep few-point ramp (ct_skin_bone) is narrowed to 30..60 % of the MRI's
# range, so its skin and bone steps become near-binary surfaces: -4.5 % at 8 samples, -5.6 %
# at 32 (so not noise), identical at 128 and 512 slices (so not the froxels' depth). Not
# explained yet: an open limit of EEVEE against the other engines, bounded here.
EEVEE_STEEP_TF_BIAS = 0.07
# F12 in Cycles with a render preset (Draft and Preview ray-march the volumes at one voxel a
# step, Final is unbiased; all denoised) against the VolViz engine, over the volume's pixels
# (tests/bridge/test_render_presets.py): measured Draft -0.33 %, Preview +0.08 %, Final -0.12 % on a
# blob with a step inside; 16 voxels a step gave -17 %.
DRAFT_PRESET_BIAS = 0.01

# -- tests/core ----------------------------------------------------------------------------
# Rounding: a value computed two ways in float64 (a round trip, a closed form, an exact
# rescaling), or through float32 storage (a table, a grid, a file's float32 column: half an
# ulp is 6e-8 relative, the bound leaves a few ulps of arithmetic).
FLOAT64_ROUNDING_ABS = 1e-12  # values of order 1
FLOAT64_ROUNDING_REL = 1e-12
FLOAT32_ROUNDING_REL = 1e-6
FLOAT32_ROUNDING_ABS = 1e-6  # beside FLOAT32_ROUNDING_REL, for the zeros
# Beside FLOAT64_ROUNDING_REL for a file's affine scaled to metres (entries ~1e-3): its zeros.
AFFINE_IN_METRES_ZERO_ABS = 1e-15
# Opacity correction against its closed form: the same float64 expression, a few ulps.
OPACITY_CLOSED_FORM_REL = 1e-14
# A tiny opacity (1e-12) keeps its digits: the naive 1 - (1 - a)^2 cancels to garbage in
# float64.
OPACITY_TINY_REL = 1e-9
# The TF's float32 LUT at a control point (u = i / (n - 1) hits each exactly): float32
# storage of colours <= 1 (half an ulp is 6e-8).
TF_LUT_CONTROL_POINT_ABS = 1e-7
# A feature band's hue sampled 1e-3 inside the band's edges, against the edges' colours
# (red, green): the bound the test states.
TF_BAND_HUE_ABS = 0.02
# cool_to_warm's middle against matplotlib's coolwarm (the mean of its two middle entries):
# a table off by one entry writes 0.938 for the grey 0.865.
COOL_TO_WARM_MIDDLE_ABS = 3e-3
# The sRGB curve at 0.5 against its IEC 61966-2-1 value, quoted to 6 decimals.
SRGB_CURVE_QUOTED_ABS = 1e-6
# A kernel of q is non-increasing: consecutive values may rise by float64 rounding only.
SPH_KERNEL_MONOTONE_SLACK = 1e-15
# A kernel's lattice sum at h >= lattice_h, against 1: what lets the deposit use the
# analytic normalisation (the bound the test's name states).
SPH_LATTICE_SUM_ABS = 1e-4
# A kernel's closed-form tail (its integral beyond a plane) against nested adaptive
# quadrature (epsabs 1e-13, 1e-14).
SPH_KERNEL_TAIL_ABS = 1e-9
# Prolonging a coarse level to the fine grid keeps its mass (r^3 fine cells per coarse one):
# float64 sums only.
SPH_PROLONG_MASS_REL = 1e-9
SPH_PROLONG_MASS_ABS = 1e-9
# The deposited mass centroid against the particle, in voxels: a half-voxel shift of a
# coarse level gives far more.
SPH_CENTROID_VOXELS = 0.02
# A particle of h = 0.6 voxel: point sampling with 2^3 sub-points moves its centroid by a
# fraction of a voxel; the separable cell integral (the default below a voxel) by less.
SPH_SUB_POINTS_CENTROID_VOXELS = 0.1
SPH_CELL_INTEGRAL_CENTROID_VOXELS = 0.05
# Particles below a voxel: the separable cell integral against the radial kernel's cell
# integrals, L1 over the voxels as a fraction of the mass (h = 0.15 and 0.4 voxel; 0.7 and
# 0.95 voxel); from h = 0.4 voxel it is below this fraction of the sub-points' error.
SPH_CELL_INTEGRALS_L1_NARROW = 0.02
SPH_CELL_INTEGRALS_L1_WIDE = 0.05
SPH_CELL_INTEGRALS_VS_SUB_POINTS = 0.75
# FE: a linear field on a tetrahedron of values ~300, stored in float32 (~3e-5).
FE_LINEAR_LARGE_VALUES_ABS = 1e-4
# FE: a voxel holding several sub-voxel cells takes their mean, ~ f at their centre.
FE_SUB_VOXEL_MEAN_ABS = 1e-3
# FE: a hexahedron's interpolation weights of a point inside it (the inverse map): they sum
# to one, are non-negative up to FE_HEX_WEIGHTS_ABS and reproduce the point within it (the
# bounds the test states).
FE_HEX_WEIGHTS_SUM_ABS = 1e-9
FE_HEX_WEIGHTS_ABS = 1e-6
# Camera fit: the box's corners lie inside the frame's margin (pixels, rounding only), and
# one touches it (within this fraction of the frame's larger side).
CAMERA_FIT_MARGIN_PX = 1e-6
CAMERA_FIT_TOUCH_REL = 1e-6
# Quality curves: interpolation on a power law is exact in log-log (float64 logs and exps).
QUALITY_CURVE_REL = 1e-9

# -- tests/gpu -----------------------------------------------------------------------------
# The Dr.Jit reference integrator (float32) against the analytic homogeneous slab.
DRJIT_REFERENCE_SLAB_ABS = 1e-5
# Pre-integration on a band TF at least ~halves the plain midpoint rule's worst error
# against the reference (measured 0.044 against 0.094: BAND_PREVIEW_ABS).
PREINTEGRATION_GAIN_RATIO = 0.6
# Mitsuba's mean image against the reference's, relative: Mitsuba averages over each pixel's
# area, the reference samples its centre.
MITSUBA_PIXEL_AREA_MEAN_REL = 0.02
# A floor under the binomial standard error of a block's mean, for expected values at 0 or 1.
MITSUBA_STDERR_FLOOR = 1e-4
# The GLSL kernels against numpy's, point by point, relative to the peak: float32 evaluation.
SPH_GLSL_KERNEL_REL = 2e-6
# SPH stability: a Shepard mean stays within the particles' values (float32 division).
SPH_SHEPARD_RANGE_REL = 1e-5
# The floor for the grid's empty voxels beside a relative bound (values ~1e3 elsewhere).
SPH_EMPTY_VOXEL_ABS = 1e-9
# A thousand coincident particles against one a thousand times: 1000 float32 additions on
# the GPU (1000 x 6e-8).
SPH_COINCIDENT_REL = 1e-4
# Slicing the box: a slice polygon's area against the regular hexagon's (float64 geometry).
SLICE_POLYGON_AREA_REL = 1e-9
# The CPU first-hit reference lands on the sphere's surface, in voxels.
FIRST_HIT_REFERENCE_VOXELS = 0.05
# Clip planes that cut nothing leave the image as it was (the bound the test states).
CLIP_PLANES_NO_CUT_ABS = 1e-6
# Pre- against post-classification with a TF linear in the value (they commute).
PRE_VS_POST_LINEAR_TF_ABS = 1e-5
# Shading with the gradient texture (the voxels' central differences, interpolated) against
# the on-the-fly central differences of the interpolated field: not the same in principle,
# the bound the test states. The shading itself must move the image by more than
# SHADING_CHANGES_IMAGE (the check can fail).
TEXTURE_VS_ON_THE_FLY_GRADIENT_ABS = 0.05
SHADING_CHANGES_IMAGE = 0.1
# A field with a hole (an inside mask): without the mask, the projection ramps towards the
# slot's 0 by more than this near it (the check can fail).
HOLE_UNMASKED_RAMP = 0.05
# Cycles at a hole, emission only, against the mesh's middle brightness: with the mask, the
# band within a voxel of the slot's faces is as bright (at least this fraction) and the
# slot dark (at most this fraction); without it the band ramps (below this fraction).
HOLE_BAND_MIN_RATIO = 0.95
HOLE_SLOT_MAX_RATIO = 0.02
HOLE_UNMASKED_BAND_MAX_RATIO = 0.85
# Label maps: the red-to-blue blend of two labels' interpolated masks (the preview at 4
# samples per voxel, the Dr.Jit reference) against its closed form.
LABEL_BLEND_ABS = 2e-3
# Label maps in the preview and Cycles (16 samples): a label's colour times the slab's
# opacity; a colour that must be absent (label 2's green between 1 and 3, a hidden label);
# a shown label at least this fraction of its opacity.
LABEL_COLOUR_ABS = 0.03
LABEL_ABSENT_MAX = 0.02
LABEL_SHOWN_MIN_RATIO = 0.9
# Stability: the eye on or inside the box's face: the centre ray against the slab integral
# over what remains (the bound the test states).
CAMERA_INSIDE_SLAB_ABS = 2e-3
# Values from 1e-30 to 1e30 on a log scale: each column's colour against u at its voxel.
LOG_SCALE_COLOUR_ABS = 2e-3
# A volume 1e5 m from the origin against the same at the origin: float32 world positions
# would be off by ~0.008 m there (a quarter voxel); volume-local marching keeps the image.
FAR_FROM_ORIGIN_ABS = 2e-3
# Denormal values render as zero: the image against an all-zero volume's (the GPU may flush
# float32 subnormals, numpy keeps them).
DENORMAL_VS_ZERO_ABS = 1e-6
# An 8-bit texture must show its quantisation (else the test sees float32).
UNORM8_MIN_ERROR = 1e-4

# -- tests/bridge --------------------------------------------------------------------------
# Blender stores object and grid matrices in float32: a voxel placed through them, and the
# column norms (ratios) of a rotated transform read back from them.
BLENDER_MATRIX_ABS = 1e-5
BLENDER_MATRIX_REL = 1e-5
# A colour quoted to 4 decimals (sRGB 200/255 linearised: 0.5776).
LINEAR_COLOUR_QUOTED_ABS = 1e-4
# Albedo 1 in a white furnace is invisible: the image's mean within this of 1, its median
# pixel within WHITE_FURNACE_MEDIAN_ABS (Monte Carlo noise at 32 spp).
WHITE_FURNACE_MEAN_ABS = 0.02
WHITE_FURNACE_MEDIAN_ABS = 0.1
# An opaque medium of albedo 0.8 under a white sky returns at most 0.8 in single scattering,
# plus noise: its 99th percentile stays below this.
OPAQUE_MEDIUM_P99_MAX = 1.2
# Values scaled by 1e-6 or 1e6 (the TF range alike) against the unscaled render: no further
# apart than two renders with different seeds (RMSE within this ratio of theirs, mean within
# VALUE_SCALE_MEAN_ABS).
VALUE_SCALE_NOISE_RATIO = 1.3
VALUE_SCALE_MEAN_ABS = 0.01
# A playback step's peak against the blob's centre at that frame, in voxels: the right step.
PLAYBACK_PEAK_VOXELS = 0.5
# Cycles with persistent data: another seed gives the same picture (mean within this
# fraction), other noise.
SEED_MEAN_REL = 0.05
# A render kept with persistent data against a fresh one, same seed: the same image; a
# narrowed TF range must move it by more than 10x this.
PERSISTENT_VS_FRESH_ABS = 1e-6
# A movie's next step (30 % different) changes the persistent render by more than this.
MOVIE_STEPS_DIFFER = 1e-4
# A sparse cloud's sum as `volviz info` reports it against numpy's (the bound the test states).
SPARSE_INFO_SUM_REL = 1e-9
# A scale bar's tick under a magnification of 1e5 against its length in true metres.
SCALE_BAR_MAGNIFIED_REL = 1e-9

# -- tests/cli -----------------------------------------------------------------------------
# A clip plane across the rays: the median cut depth within this many ray steps of the plane
# (the test's bound beside CLIP_PLANE_CUT_STEPS per ray); away from it (0.01) the kept
# side's opacity is the full slab's.
CLIP_PLANE_MEDIAN_CUT_STEPS = 0.1
CLIP_PLANE_KEPT_ALPHA_REL = 1e-3
# A SWIFT snapshot's named length unit (AU, km, ...) against the snapshot's own value.
SWIFT_NAMED_UNIT_REL = 1e-3
# A legend tick's row (pixels) against its value's place on the bar: float64 arithmetic.
LEGEND_TICK_ROW_PX = 1e-9
# A legend tick's printed label against its value.
LEGEND_LABEL_REL = 1e-6
# The quality study: halving the step divides a second-order error by about 4 (at least
# this here); the naive scheme equals the opacity-corrected one at one sample per voxel;
# the SPH resampling's mass error stays below STUDY_SPH_MASS_ERROR.
STUDY_SECOND_ORDER_MIN_RATIO = 2.5
STUDY_NAIVE_AT_ONE_SAMPLE_REL = 1e-5
STUDY_SPH_MASS_ERROR = 1e-4

# -- tests/journeys ------------------------------------------------------------------------
# `volviz check` on the lit scene: the RMSE over the image's range, where Cycles' noise is
# not below the difference; and the check's own pass (the bounds the test states).
LIT_CHECK_RMSE_OVER_RANGE = 0.01
LIT_CHECK_PASS_RMSE_OVER_RANGE = 0.02
# A rendered orbit frame against `volviz preview` from that frame's camera (given as text
# to 12 digits).
ORBIT_FRAME_VS_PREVIEW_ABS = 2e-4
# A keyed TF range and clip plane rendered as frame 3 against the still set by hand (the
# same seed).
KEYED_VS_HAND_FRAME_ABS = 1e-5
# A slow-motion frame against the baked step it shows, relative to its difference from the
# next step.
SAME_STEP_VS_OTHER_RATIO = 1e-3
# The gallery's check: the power to see a 1 % bias in its 3 runs.
GALLERY_DETECTABLE_BIAS = 0.01
# A baked series' maxima step by exactly 2.5 (T = x + 10 t at the same voxels): float32.
BAKED_SERIES_MAXIMA_ABS = 1e-4
# Steps interpolated on the GPU against the baked in-between file (the bound the test states).
INTERPOLATED_VS_BAKED_STEP_ABS = 2e-5

# -- tests/ui ------------------------------------------------------------------------------
# Stereo: off-axis eyes see the convergence point on the same pixel (centroids, pixels);
# parallel eyes see it f b / D pixels apart (relative), or in the viewport's stereo pair
# (pixels).
STEREO_CONVERGENCE_PX = 0.05
STEREO_PARALLEL_DISPARITY_REL = 0.02
STEREO_DISPARITY_PX = 0.5
# `volviz preview`'s EXR against render_offscreen in this process from the camera it reports.
PREVIEW_EXR_VS_OFFSCREEN_ABS = 1e-6
# F12 of isosurfaces with the VolViz engine against render_offscreen from the scene's camera.
ISO_ENGINE_VS_PREVIEW_ABS = 1e-5

# The library's Scene.render against `volviz render` of the scene it saved: the same Cycles
# frame (the frame number its seed) in two processes; linear RGB per pixel.
LIBRARY_CYCLES_SAME_SEED = 0.0

# The notebook's images show their volumes: the share of pixels that differ from the corner's
# background by more than 8 of 255 in some channel (seen 0.06-0.37: the SPH ball's Cycles frame
# the least; an empty frame is 0).
NOTEBOOK_IMAGE_FILL = 0.03

# The SPH GPU pass run twice on the same particles: float32 atomic adds in the order the
# threads take (seen: 3.3e-6 absolute at values ~0.7, 5e-7 relative); relative, and absolute
# against the field's largest value.
SPH_GPU_ORDER = 1e-5

# Derivatives of a field linear in space (a rotation's curl, a source's divergence): exact in
# exact arithmetic; the field's float32 storage leaves up to 3e-6 (seen) at values ~1.
VECTOR_LINEAR_EXACT = 2e-5

# A probe of a multilinear field (which trilinear interpolation holds exactly) against the
# polynomial: the field's float32 storage (values ~1).
PROBE_EXACT = 1e-6

# Streamlines (core/streamlines.py, tolerance 1e-9 a step): a rotation's circles after three
# turns, relative radius drift; the end of an ABC-flow line against solve_ivp (DOP853, rtol
# 1e-10) on the same trilinear field, world units (local tolerance 1e-10 a step, 100-ish steps).
STREAMLINE_CIRCLE_RADIUS = 1e-7  # seen 1.5e-8
STREAMLINE_ABC = 2e-8  # seen 1.8e-9

# SPH velocities resampled as mass-weighted means (sum m v W / sum m W) of a rigid rotation
# v = w x (x - c): the error in units of |w| h. Everywhere a voxel has mass, the kernel's
# first moment is at most about h off the voxel (one-sided at the edge: seen 0.72 on a
# jittered lattice); inside, more than 2h from the edge, a uniform lattice's moments cancel
# (float32 storage, and the coarse levels' prolongation: seen 1.7e-5); a jittered lattice
# (0.3 of the spacing) leaves its aliasing, seen 0.046.
SPH_VECTOR_ROTATION_BY_H = 1.0
SPH_VECTOR_LATTICE_INTERIOR = 1e-4
SPH_VECTOR_JITTERED_INTERIOR = 0.1

# The streamlines journey (tests/journeys/test_streamlines.py): a pixel is a line's where the
# render with the lines differs from the one without by more than this (linear RGB; Cycles'
# noise at 8 spp over the faint volume stays under it, the lines emit ~0.3-1); the lines of a
# resampled rigid rotation keep their radius and height within this many h (the resampled
# field's error is bounded by h, tests/core/test_sph_vectors.py); each engine's line pixels
# within a pixel of the other's, this fraction of them (tube edges antialiased differently).
STREAMLINE_PIXEL_DIFFERENCE = 0.08
STREAMLINE_RESAMPLED_RADIUS_BY_H = 1.0
STREAMLINE_ENGINES_OVERLAP = 0.9
# A line's length against --max-length in a non-uniform field: the last step's time is set
# from the speed at its start, the speed changes along it (seen 4e-5 relative).
STREAMLINE_LENGTH_REL = 1e-3

# The GPU streamline pass (float32) against the CPU reference (float64), same settings: the
# lines' points (fixed steps) or ends (adaptive: float32's error estimates choose other steps)
# after 60 voxels of a rotation and an ABC flow at 32^3, in voxels; a rotation's circles'
# radius drift beyond the reference's own (1.1 times it), relative: float32's rounding.
STREAMLINE_GPU_VS_CPU_VOXELS = 0.05
STREAMLINE_GPU_CIRCLE_RADIUS = 2e-6

# Glyph arrows (Geometry Nodes, realised): each tip against point + v / |v| * length * |v| / max,
# world units; float32 vertex positions of values ~1.
GLYPH_TIP = 1e-5

# Pathlines (core/pathlines.py): a uniform field linear in time, x = x0 + a t + b t^2 / 2,
# which the time blend holds and RK4 integrates exactly (float32 field storage: seen 4e-7);
# a steady rotation's particles on their circles at the angle w t (RK4, 4 substeps a frame
# of 0.05 rad: seen 2e-9 relative).
PATHLINE_QUADRATIC = 1e-6
PATHLINE_ROTATION_REL = 1e-6
