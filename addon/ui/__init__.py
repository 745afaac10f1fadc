"""What the user sees and touches in Blender: property groups, panels, preferences, the
import menu and dialogs, the TF editor, the legend overlay, the viewport's draw and frame
handlers, the VolViz render engine and the stepped (progress, Esc) operator mixin. Imports
``addon.bridge``, ``gpu_shaders``, ``reference`` and ``core``."""
