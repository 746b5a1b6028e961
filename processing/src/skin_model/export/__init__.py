"""Exports of a face model package to other renderers' formats (docs/rendering.md, "Exports").

One file per format: :mod:`.mitsuba_scene` (Mitsuba 3), :mod:`.gltf` (glTF 2.0),
:mod:`.usd_materialx` (OpenUSD with a MaterialX OpenPBR material); the shared
parts are :mod:`.tangent_space` (normal maps in a renderer's tangent frame)
and :mod:`.lobe_fit` (Torrance-Sparrow to a GGX lobe, for the formats that
have no Beckmann lobe).  :mod:`.mitsuba_render` renders a Mitsuba export, the
outside judge of ``dome render``.
"""
