"""Parts, bins and scene recipes: everything upstream of the simulator.

Public entry points:

- :func:`scenes.library.load_part` -- a built-in part by name or a user mesh by path.
- :func:`scenes.library.builtin_names` -- the names of the built-in parts.
- :class:`scenes.recipe.SceneRecipe` -- what a scene is made of, round-tripping through JSON.
"""
