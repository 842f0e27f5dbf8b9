"""Exporters: build bytes or arrays from leafwind's results; one writer puts them on disk.

Submodules are imported on demand (``leafwind.export.arrays``, ...), so that importing
the package never pulls in a video or glTF dependency.
"""
