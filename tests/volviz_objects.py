"""The one test-side question "is this a VolViz volume": the Volume objects VolViz made."""


def volviz_volumes(scene) -> list:
    """The scene's VolViz volumes (Volume objects with ``volviz.is_volume``), in its order."""
    return [o for o in scene.objects if o.type == "VOLUME" and o.volviz.is_volume]
