# SPDX-License-Identifier: GPL-3.0-or-later
"""Light-direction inputs driven from a light object (shadows, classic SPS, pattern shadows).

Bumpkit's light-direction inputs all mean L, from the surface towards the light (world space),
as in N·L. A sun has one direction everywhere, so drivers set the input itself; every other
light (point, spot, area) and any other object counts from the shading point to its
position, so L changes per pixel: three nodes, ``normalize(light position − Position)``,
feed the input, and drivers keep the light position up to date.
"""

HELPER = "bumpkit_light"  # custom property on the nodes added for a positional light


def _add_drivers(tree, path, light, row):
    """Drivers on the three components of ``path`` in ``tree``: ``matrix_world[row][i]``.

    RNA stores matrices column-major, so ``matrix_world[row]`` is a column: 2 is the local
    +Z axis (a sun shines along −Z), 3 the translation.
    """
    for index in range(3):
        driver = tree.driver_add(path, index).driver
        driver.type = "SCRIPTED"
        variable = driver.variables.new()
        variable.name = "value"
        variable.type = "SINGLE_PROP"
        variable.targets[0].id_type = "OBJECT"
        variable.targets[0].id = light
        variable.targets[0].data_path = f"matrix_world[{row}][{index}]"
        driver.expression = "value"


def _helper_chain(socket):
    """The helper nodes that feed ``socket`` (Normalize, Subtract, Geometry), or ``[]``."""
    chain, current = [], socket
    while current is not None and current.links and current.links[0].from_node.get(HELPER):
        node = current.links[0].from_node
        chain.append(node)
        current = next((s for s in node.inputs if s.links), None)
    return chain


def _remove(socket):
    """Undo :func:`drive_light_direction` on ``socket``: its drivers and its helper nodes."""
    tree = socket.id_data
    helpers = _helper_chain(socket)
    driven = [socket] + [s for node in helpers for s in node.inputs if s.bl_idname == "NodeSocketVector"]
    for path in [s.path_from_id("default_value") for s in driven]:
        for index in range(3):
            tree.driver_remove(path, index)
    for name in [node.name for node in helpers]:  # by name: removing a node can move the others
        tree.nodes.remove(tree.nodes[name])


def drive_light_direction(socket, light):
    """Make the vector input ``socket`` (a node input) the unit direction *towards* ``light``.

    A sun: drivers set the socket to its +Z axis. Any other light or object: three nodes
    compute ``normalize(position of light − Position)`` per shading point into the socket
    (drivers on the Subtract node follow the light). Calling it again replaces what it made
    before; ``light=None`` removes it (the socket keeps its last value).
    """
    tree = socket.id_data
    path = socket.path_from_id()  # adding or removing nodes can move sockets: found again by path
    _remove(socket)
    if light is None:
        return
    socket = tree.path_resolve(path)
    if getattr(light, "type", None) == "LIGHT" and light.data.type == "SUN":
        _add_drivers(tree, socket.path_from_id("default_value"), light, row=2)
        return
    location = socket.node.location.copy()
    geometry = tree.nodes.new("ShaderNodeNewGeometry")
    towards = tree.nodes.new("ShaderNodeVectorMath")
    towards.operation = "SUBTRACT"
    unit = tree.nodes.new("ShaderNodeVectorMath")
    unit.operation = "NORMALIZE"
    for offset, helper in enumerate((geometry, towards, unit)):
        helper[HELPER] = True
        helper.label = ("Shading Point", f"Towards {light.name}", "Light Direction")[offset]
        helper.location = (location.x - 200.0 * (3 - offset), location.y - 400.0)
    tree.links.new(geometry.outputs["Position"], towards.inputs[1])
    tree.links.new(towards.outputs["Vector"], unit.inputs[0])
    tree.links.new(unit.outputs["Vector"], tree.path_resolve(path))
    _add_drivers(tree, towards.inputs[0].path_from_id("default_value"), light, row=3)


def driving_light(socket):
    """The object :func:`drive_light_direction` made ``socket`` follow, or ``None``."""
    tree = socket.id_data
    driven = [socket] + [node.inputs[0] for node in _helper_chain(socket) if node.bl_idname == "ShaderNodeVectorMath"]
    paths = {s.path_from_id("default_value") for s in driven if not s.is_linked}
    for fcurve in tree.animation_data.drivers if tree.animation_data else ():
        if fcurve.data_path in paths and fcurve.driver.variables:
            return fcurve.driver.variables[0].targets[0].id
    return None
