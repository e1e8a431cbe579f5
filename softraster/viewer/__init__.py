"""``softraster view``: the report's interactive viewer, with the numpy oracle beside OpenGL.

Layers (docs/viewer.md):

* :mod:`.state`: what the controls may set (camera, model, light, material, program, size from
  the panel), the model catalogue, orbit and zoom, and the scene ``.toml`` of a view;
* :mod:`.analysis`: the pixel inspector's values, the comparison numbers, the depth curves and
  the ``--state-out`` document;
* :mod:`.worker` and :mod:`.session`: the background renders (newest request wins);
* :mod:`.app`: the window (imgui-bundle), which only draws and forwards input; the only module
  that imports imgui.

Everything but :mod:`.app` works without a display and without imgui-bundle.
"""

from .analysis import STATE_KEYS, comparison_numbers, depth_curves, pixel_values, state_document
from .session import ViewerSession
from .state import ViewerState, default_scene, scene_toml

__all__ = ["STATE_KEYS", "ViewerSession", "ViewerState", "comparison_numbers", "default_scene", "depth_curves",
           "pixel_values", "scene_toml", "state_document"]
