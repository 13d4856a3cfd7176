"""The asset library, as data: palettes, material tables, finishes and the texture library
that `make_textures.py` draws. It lives in the repository's top-level `assets/` and installs
as `kitchen_sim.assets` (`kitchen_sim.scene.styles` reads it)."""
