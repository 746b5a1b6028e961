"""Rendering the face model package under the dome's own cameras and lights.

One idea per module:

* :mod:`.scene` -- what a render is asked for (camera, light, BRDF, passes);
* :mod:`.raster` -- which triangle each pixel sees (z-buffer, perspective-correct);
* :mod:`.lights` -- calibrated LED point sources with their beams, distant environments;
* :mod:`.shadows` -- shadow maps, only where the mesh can occlude itself;
* :mod:`.specular` -- Torrance-Sparrow / Blinn-Phong on per-view micro-normals;
* :mod:`.texture_space` -- the surface at every texel (positions, areas);
* :mod:`.dipole_integral` -- the dipole integrated over the surface irradiance (Eq. 6, 7);
* :mod:`.renderer` -- the passes put together;
* :mod:`.output` -- linear EXR and tone-mapped PNG;
* :mod:`.compare` -- renders against the captured photographs per face region (Fig. 7).

It reads only the face model package and the calibration set; it shares no
code with the simulators' renderer, which makes the photographs it is
compared with.
"""

from skin_model.render.renderer import Render, render_face
from skin_model.render.scene import RenderScene, scaled_camera, scene_for_dome

__all__ = ["Render", "RenderScene", "render_face", "scaled_camera", "scene_for_dome"]
