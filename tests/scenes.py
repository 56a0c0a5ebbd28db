# SPDX-License-Identifier: GPL-3.0-or-later
"""Scenes the tests share, built from the render driver's blocks."""

from bumpkit import render


def plane_grid(names, *, columns=None, size=1.0, material=None, **camera):
    """One UV plane of side ``size`` per name, in rows of ``columns`` (default: one row) centred
    on the origin, the first row on top, and an orthographic camera (``camera``: its view and
    azimuth) whose view spans the columns exactly. Returns the planes; with ``material``, each
    plane uses it. Rendered at ``columns × n`` by ``rows × n`` pixels, each plane fills an
    n × n block, in reading order."""
    names = list(names)
    columns = columns or len(names)
    rows = -(-len(names) // columns)
    planes = []
    for index, name in enumerate(names):
        column, row = index % columns, index // columns
        location = (size * (column - (columns - 1) / 2), size * ((rows - 1) / 2 - row), 0.0)
        plane = render.uv_plane(size=size, name=name, location=location)
        if material is not None:
            plane.data.materials.append(material)
        planes.append(plane)
    render.camera_ortho(scale=size * columns, **camera)
    return planes
