"""Tasks: plain functions over meshes, shapes and plugins that return result objects with metrics.

* :mod:`specframe.tasks.compress` — sparse approximation of vertex coordinates by patches
  (chapter 3 of the method) and the Karni–Gotsman baseline; :func:`compress`, :func:`decompress`.
* :mod:`specframe.tasks.codec` — the compressed-mesh file format (``.sfc``).
"""
