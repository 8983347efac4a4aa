"""The scene layer: bpy code that is neither an operator nor UI.

Operators gather what the artist chose and call into here or into ``core``;
this package turns Blender data into plain data and back:

- :mod:`.libraries`: the scene's list of sprite libraries, paths relative to the .blend.
- :mod:`.images`: numpy RGBA <-> ``bpy.data.images``, showing an image in an editor.
- :mod:`.keyframes`: F-curves on Blender 4.2 (``action.fcurves``) and 5.0 (channel bags).
- :mod:`.actors`: sprite actor planes, their material and preview image.
- :mod:`.spec_from_scene`: actors, curves, empties and markers -> the spec dict ``solve`` reads.
- :mod:`.apply_solution`: solved tracks -> keyframes; the stored solution and its cost rows.
- :mod:`.solve`: plan, run and apply a solve (the Solve operator and ``animate``).
- :mod:`.bake`: plan, run and apply a bake into the scene's Bake Folder.
- :mod:`.preview`: the frame-change handler that shows each actor's current sprite.
- :mod:`.browser`: the tagging tool's sprite browser.
"""
