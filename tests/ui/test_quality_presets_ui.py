"""The panel's quality presets on a real volume object: choosing one sets the knobs it names,
editing a knob makes it Custom, and the panel prints every preset's price."""

from __future__ import annotations

import json

import pytest

from volviz.core import quality_presets


class RecordingLayout:
    """Stands in for a panel's ``UILayout`` (there is no window headless): records the
    labels and properties drawn, so the real draw code runs end to end."""

    def __init__(self, log=None):
        self.log = log if log is not None else []

    def _child(self, *args, **kwargs):
        return RecordingLayout(self.log)

    row = column = box = split = _child

    def label(self, text="", **kwargs):
        self.log.append(("label", text))

    def prop(self, data, name, **kwargs):
        assert hasattr(data, name), name  # a misspelt property fails here, as it would in Blender
        self.log.append(("prop", name))

    def operator(self, idname, **kwargs):
        self.log.append(("operator", idname))
        return type("Props", (), {})()

    def separator(self, **kwargs):
        pass

    def template_icon(self, icon_value=0, **kwargs):
        assert icon_value > 0  # an image's preview: the histogram picture
        self.log.append(("icon", icon_value))

    def template_color_ramp(self, data, name, **kwargs):
        assert hasattr(data, name), name
        self.log.append(("color_ramp", name))

    def template_curve_mapping(self, data, name, **kwargs):
        assert hasattr(data, name), name
        self.log.append(("curve_mapping", name))


def test_choosing_a_preset_sets_its_knobs_and_editing_one_makes_it_custom(addon, volume_obj):
    import bpy

    settings = volume_obj.volviz
    assert settings.quality == "preview"  # the defaults are the Preview preset
    settings.quality = "final"
    final = quality_presets.PRESET_BY_NAME["final"]
    assert settings.samples_per_voxel == pytest.approx(final.samples_per_voxel)
    assert settings.classification == final.classification and settings.jitter == final.jitter
    assert bpy.context.scene.cycles.samples == final.render_samples
    settings.samples_per_voxel = 3.0
    assert settings.quality == "custom"
    settings.quality = "draft"
    assert settings.quality == "draft" and settings.samples_per_voxel == pytest.approx(0.5)


def test_the_panel_prints_each_presets_price_from_the_study_or_an_estimate(addon, volume_obj):
    record = addon.addon.bridge.study_record
    path = record.record_path()
    assert path is not None
    path.unlink(missing_ok=True)
    layout = RecordingLayout()
    addon.addon.ui.panels.draw_volume_settings(layout, volume_obj)
    labels = [text for kind, text in layout.log if kind == "label"]
    for preset in quality_presets.PRESETS:
        line = next(t for t in labels if t.startswith(preset.label + ":"))
        assert line.endswith("(estimate)")
    assert ("prop", "quality") in layout.log

    # A study recorded here replaces the estimates with its measurements.
    study = {
        "settings": {"size": {"preview_grid": 8}},
        "sweeps": [
            {
                "name": "preview",
                "measurements": [
                    {"variant": p.study_variant, "value": p.samples_per_voxel, "seconds": 0.5, "errors": {"rmse": 0.01}}
                    for p in quality_presets.PRESETS
                ],
            }
        ],
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(study))
    try:
        layout = RecordingLayout()
        addon.addon.ui.panels.draw_volume_settings(layout, volume_obj)
        labels = [text for kind, text in layout.log if kind == "label"]
        assert any(t.startswith("Final: 500 ms, RMSE 0.01 (measured)") for t in labels), labels
    finally:
        path.unlink()
