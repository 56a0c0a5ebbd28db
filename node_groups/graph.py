# SPDX-License-Identifier: GPL-3.0-or-later
"""A small helper that lets a node-group builder read like the listing it implements.

Sockets are wrapped in :class:`S`, whose operators emit Math nodes (floats) or Vector Math
nodes (when either side is a vector), so an unrolled loop is an ordinary Python loop::

    g = Graph(tree)
    uv, view = g.input("UV"), g.input("View")
    step = view / view.z * (-depth / steps)
    for _ in range(steps):
        uv = uv + step.xy0()
    g.output("UV", uv)

New nodes are placed in columns by their depth in the graph, so the result is readable in
the editor. Infrastructure only: the techniques live in their own builder modules.

Build time: every edit of a node tree through the Python API (a new node, a link, a property)
makes Blender update the whole tree, so an edit costs time in proportion to the nodes already
in it and a flat unrolled loop of N stages builds in O(N²). :meth:`Graph.repeat` builds a loop
body once, into a group, and reuses it through groups of 2, 4, 8 … bodies, and
:meth:`Graph.call` reuses one group for steps that differ only in constants, so each tree
stays small; renders compile the same nodes as the flat build (group nodes are inlined).
From Blender 5.0 a repeat can be one Repeat Zone around one call of the step group
(:attr:`Graph.zone_loops`): Cycles unrolls it when it compiles, EEVEE compiles a loop.
While :func:`ensure_group` builds a group, only new nodes, links, group interfaces and the
properties a new node does not hold already update it: node locations wait for one
``foreach_set`` at the end of the build, and each node's constant inputs go in one
``foreach_set`` (a write that updates nothing).
"""

import hashlib
import json
from dataclasses import dataclass

import bpy

from ..addon import compat
from ..addon.core.params import Param  # add_param reads one; importable from here too

FLOAT_TYPES = ("VALUE", "INT", "BOOLEAN")


class S:
    """A node output socket with arithmetic. Floats mix in freely: ``s * 2.0``, ``1 - s``."""

    __slots__ = ("graph", "socket")

    def __init__(self, graph, socket):
        self.graph, self.socket = graph, socket

    @property
    def is_vector(self):
        return self.socket.type in ("VECTOR", "RGBA")

    # arithmetic ---------------------------------------------------------------------------
    def _binary(self, other, op, swap=False):
        a, b = (other, self) if swap else (self, other)
        if self.is_vector or (isinstance(other, S) and other.is_vector):
            return self.graph.vmath(op, a, b)
        return self.graph.math(op, a, b)

    def __add__(self, o): return self._binary(o, "ADD")
    def __radd__(self, o): return self._binary(o, "ADD", swap=True)
    def __sub__(self, o): return self._binary(o, "SUBTRACT")
    def __rsub__(self, o): return self._binary(o, "SUBTRACT", swap=True)
    def __mul__(self, o): return self._binary(o, "MULTIPLY")
    def __rmul__(self, o): return self._binary(o, "MULTIPLY", swap=True)
    def __truediv__(self, o): return self._binary(o, "DIVIDE")
    def __rtruediv__(self, o): return self._binary(o, "DIVIDE", swap=True)
    def __pow__(self, o): return self.graph.math("POWER", self, o)
    def __neg__(self): return self * -1.0

    # components ---------------------------------------------------------------------------
    def _separate(self):
        return self.graph.separate(self)

    @property
    def x(self): return self._separate()[0]
    @property
    def y(self): return self._separate()[1]
    @property
    def z(self): return self._separate()[2]


class Graph:
    """Builds nodes into ``tree`` (a node group) with automatic column layout."""

    COLUMN = 200.0
    ROW = 170.0

    def __init__(self, tree):
        self.tree = tree
        self._layout = _layouts_building.get(tree.as_pointer()) or _Layout(deferred=False)
        self._column_rows = {}
        self._separated = {}
        self._group_in = next((n for n in tree.nodes if n.bl_idname == "NodeGroupInput"), None)
        self._group_out = next((n for n in tree.nodes if n.bl_idname == "NodeGroupOutput"), None)
        # the step groups (by name) whose repeats are one Repeat Zone each instead of unrolled
        # groups, here and in the groups this graph calls: Blender 5.0+ only (compat.shader_repeat_zones)
        self.zone_loops = set()

    # placement ----------------------------------------------------------------------------
    def _place(self, node, inputs):
        column = 1 + max((self._layout.column_of(s.socket.node) for s in inputs if isinstance(s, S)), default=0)
        row = self._column_rows.get(column, 0)
        self._column_rows[column] = row + 1
        self._layout.place(node, (column * self.COLUMN, -row * self.ROW), column)

    # wiring -------------------------------------------------------------------------------
    def _wire(self, sockets, pairs):
        """Link each S of ``pairs`` (socket, value) to its socket and set the other values, those
        of one socket collection ``sockets`` (a node's inputs) in one write."""
        constants = []
        for socket, value in pairs:
            if isinstance(value, S):
                self.tree.links.new(value.socket, socket)
            elif value is not None:
                constants.append((socket, value))
        if constants:
            _set_values(sockets, constants, batched=self._layout.deferred)

    def _connect(self, value, socket):
        self._wire(socket.node.inputs, [(socket, value)])

    def node(self, bl_idname, inputs=(), *, label=None, **properties):
        """A node of type ``bl_idname``; ``inputs`` maps input names or indices to values/sockets.

        Returns the node; wrap its outputs with :meth:`out`.
        """
        node = self.tree.nodes.new(bl_idname)
        for key, value in properties.items():
            _set_property(node, key, value, batched=self._layout.deferred)
        if label:
            node.label = label
        items = inputs.items() if isinstance(inputs, dict) else enumerate(inputs)
        items = list(items)
        self._wire(node.inputs, [(node.inputs[key], value) for key, value in items])
        self._place(node, [v for _, v in items])
        return node

    def out(self, node, name=0):
        return S(self, node.outputs[name])

    def math(self, operation, a, b=None, c=None, *, clamp=False):
        clamping = {"use_clamp": True} if clamp else {}  # off in a new node: one tree update less
        node = self.node("ShaderNodeMath", [a, b, c], operation=operation, **clamping)
        return self.out(node)

    def vmath(self, operation, a, b=None, c=None):
        """Vector Math; scalar results (DOT_PRODUCT, LENGTH, DISTANCE) come from the Value output."""
        node = self.tree.nodes.new("ShaderNodeVectorMath")
        _set_property(node, "operation", operation, batched=self._layout.deferred)
        vector_inputs = [s for s in node.inputs if s.type == "VECTOR"]
        operands = [v for v in (a, b, c) if v is not None]
        if operation == "SCALE":
            self._wire(node.inputs, [(node.inputs[0], a), (node.inputs["Scale"], b)])
        else:
            self._wire(node.inputs, list(zip(vector_inputs, operands)))
        self._place(node, operands)
        scalar = operation in ("DOT_PRODUCT", "LENGTH", "DISTANCE")
        return self.out(node, "Value" if scalar else "Vector")

    def separate(self, vector):
        key = vector.socket.as_pointer()
        if key not in self._separated:
            node = self.node("ShaderNodeSeparateXYZ", [vector])
            self._separated[key] = tuple(self.out(node, i) for i in range(3))
        return self._separated[key]

    def combine(self, x=0.0, y=0.0, z=0.0):
        return self.out(self.node("ShaderNodeCombineXYZ", [x, y, z]))

    def value(self, number, label=None):
        node = self.node("ShaderNodeValue", label=label)
        self._wire(node.outputs, [(node.outputs[0], number)])
        return self.out(node)

    def mix(self, factor, a, b):
        """(1 - factor)·a + factor·b for floats or vectors (a Mix node)."""
        vector = any(isinstance(v, S) and v.is_vector for v in (a, b))
        node = self.tree.nodes.new("ShaderNodeMix")
        _set_property(node, "data_type", "VECTOR" if vector else "FLOAT", batched=self._layout.deferred)
        sockets = [s for s in node.inputs if s.enabled]
        self._wire(node.inputs, list(zip(sockets, (factor, a, b))))
        self._place(node, [factor, a, b])
        return S(self, next(s for s in node.outputs if s.enabled))

    # helpers with names -------------------------------------------------------------------
    def min(self, a, b): return self.math("MINIMUM", a, b)
    def max(self, a, b): return self.math("MAXIMUM", a, b)
    def clamp(self, a, lo=0.0, hi=1.0): return self.max(self.min(a, hi), lo)
    def abs(self, a): return self.math("ABSOLUTE", a)
    def floor(self, a): return self.math("FLOOR", a)
    def fract(self, a): return self.math("FRACT", a)
    def sqrt(self, a): return self.math("SQRT", a)
    def less(self, a, b): return self.math("LESS_THAN", a, b)
    def greater(self, a, b): return self.math("GREATER_THAN", a, b)
    def dot(self, a, b): return self.vmath("DOT_PRODUCT", a, b)
    def cross(self, a, b): return self.vmath("CROSS_PRODUCT", a, b)
    def normalize(self, a): return self.vmath("NORMALIZE", a)
    def length(self, a): return self.vmath("LENGTH", a)
    def scale(self, vector, factor): return self.vmath("SCALE", vector, factor)

    # functions and loops ------------------------------------------------------------------
    def call(self, name, options, body, inputs):
        """The outputs of ``body`` built once into a group and used here, as a dict of S.

        ``body(g, inputs)`` builds into graph ``g`` from a dict of S (float or vector sockets)
        and returns a dict of outputs. ``inputs`` maps names to S or numbers (a number sets the
        socket, so calls with different constants share the group). ``name`` and ``options``
        (JSON-able: everything ``body`` depends on besides its inputs) name the group and decide
        when it is reused. The group's repeats are zones where this graph's are (``zone_loops``,
        part of its signature then).
        """
        kinds = {key: _socket_type(value) for key, value in inputs.items()}
        group = _function_group(name, options, body, kinds, zone_loops=self.zone_loops)
        node = self.node("ShaderNodeGroup", inputs, node_tree=group)
        return self._outputs(node)

    def repeat(self, times, name, options, body, state, shared):
        """The state after ``times`` steps of an unrolled loop, as a dict of S.

        ``body(g, state, shared)`` builds one step into graph ``g`` from dicts of S and returns
        the next state: the keys of ``state``, plus any extra outputs (of the last step).
        ``shared`` holds the values every step reads; ``name`` and ``options`` as for
        :meth:`call`. Numbers in ``state`` or ``shared`` become Value nodes. A step group named
        in ``zone_loops`` is called in a Repeat Zone of ``times`` iterations instead.
        """
        state = {key: self._socket_value(value) for key, value in state.items()}
        if times == 0:
            return state
        shared = {key: self._socket_value(value) for key, value in shared.items()}
        step = self._step_group(name, options, body, state, shared)
        if name in self.zone_loops:
            return self._repeat_zone(times, step, state, shared)
        return self._repeated_groups(times, step, state, shared)

    def _repeated_groups(self, times, step, state, shared):
        """``times`` steps of the group ``step`` as Group nodes in a row, one per power of two of
        ``times`` (largest first), each using the group of that many steps."""
        result = state
        for count in sorted(_powers_of_two(times), reverse=True):
            carried = {key: result[key] for key in state}
            node = self.node("ShaderNodeGroup", {**carried, **shared}, node_tree=_repeated_group(step, count))
            result = self._outputs(node)
        return result

    def _step_group(self, name, options, body, state, shared):
        """The group of one step of :meth:`repeat` (state and shared values as S)."""
        if set(state) & set(shared):
            raise ValueError(f"repeat {name!r}: state and shared values need distinct names, "
                             f"got {', '.join(state)} and {', '.join(shared)}")

        def step_body(g, values):
            result = body(g, {key: values[key] for key in state}, {key: values[key] for key in shared})
            if set(state) - set(result) or set(shared) & set(result):
                raise ValueError(f"repeat {name!r}: the step must return every state value ({', '.join(state)}) "
                                 f"and no shared one ({', '.join(shared)}), got {', '.join(result)}")
            return result

        kinds = {key: _socket_type(value) for key, value in (*state.items(), *shared.items())}
        return _function_group(name, options, step_body, kinds)

    def _repeat_zone(self, times, step, state, shared):
        """``times`` calls of the group ``step`` in one Repeat Zone (Blender 5.0+): the state
        values and the step's extra outputs are its items (an extra one starts at zero, as the
        zone needs a value before the first step), the shared values come from outside it."""
        zone_in = self.tree.nodes.new("GeometryNodeRepeatInput")
        zone_out = self.tree.nodes.new("GeometryNodeRepeatOutput")
        zone_in.label = zone_out.label = step.name
        zone_in.pair_with_output(zone_out)
        outputs = [item for item in step.interface.items_tree if item.in_out == "OUTPUT"]
        for item in outputs:
            zone_out.repeat_items.new(ZONE_ITEM_TYPES[item.socket_type], item.name)
        self._connect(times, zone_in.inputs["Iterations"])
        for item in outputs:
            self._connect(state.get(item.name, 0.0), zone_in.inputs[item.name])
        self._place(zone_in, list(state.values()))
        inside = {key: S(self, zone_in.outputs[key]) for key in state}
        node = self.node("ShaderNodeGroup", {**inside, **shared}, node_tree=step)
        node[ZONE_ITERATIONS] = times  # what a render compiles: count_nodes
        for item in outputs:
            self._connect(S(self, node.outputs[item.name]), zone_out.inputs[item.name])
        self._place(zone_out, [S(self, node.outputs[0])])
        return {item.name: S(self, zone_out.outputs[item.name]) for item in outputs}

    def _unroll_zone(self, node):
        """Replace the Repeat Zone around ``node`` (the Group node of a step group that
        :meth:`_repeat_zone` built, in a loaded tree) by :meth:`_repeated_groups` of as many steps,
        fed and read as the zone was. The zone's items are the step group's outputs, in order."""
        step, times = node.node_tree, node[ZONE_ITERATIONS]
        zone_in = next((link.from_node for socket in node.inputs for link in socket.links
                        if link.from_node.bl_idname == "GeometryNodeRepeatInput"), None)
        zone_out = next((link.to_node for socket in node.outputs for link in socket.links
                         if link.to_node.bl_idname == "GeometryNodeRepeatOutput"), None)
        if step is None or zone_in is None or zone_out is None:
            return  # not a zone as built (edited by hand): left as it is
        _read_saved_as_dots(step)  # the groups of its repeats hold its signature: this Blender's first
        items = [socket.name for socket in node.outputs]
        state = {name: self._fed(zone_in.inputs[1 + i]) for i, name in enumerate(items) if name in node.inputs}
        shared = {socket.name: self._fed(socket) for socket in node.inputs if socket.name not in state}
        loaded = {n.as_pointer() for n in self.tree.nodes}
        result = self._repeated_groups(times, step, state, shared)
        for i, name in enumerate(items):
            for link in list(zone_out.outputs[i].links):
                self.tree.links.new(result[name].socket, link.to_socket)
        x, y = zone_in.location
        chain = [n for n in self.tree.nodes if n.as_pointer() not in loaded]
        for i, chained in enumerate(chain):
            chained.location = (x + i * self.COLUMN, y)
        for removed in (zone_in, node, zone_out):
            self.tree.nodes.remove(removed)

    def _fed(self, socket):
        """What feeds the input ``socket``: the output linked to it as S, else its value."""
        if socket.is_linked:
            return S(self, socket.links[0].from_socket)
        value = socket.default_value
        return tuple(value) if hasattr(value, "__len__") else value

    def _outputs(self, node):
        return {socket.name: S(self, socket) for socket in node.outputs}

    def _socket_value(self, value):
        return value if isinstance(value, S) else self.value(float(value))

    # group interface ----------------------------------------------------------------------
    def input(self, name):
        if self._group_in is None:
            self._group_in = self.tree.nodes.new("NodeGroupInput")
            self._layout.place(self._group_in, (0.0, 0.0))
        return S(self, self._group_in.outputs[name])

    def output(self, name, value):
        if self._group_out is None:
            self._group_out = self.tree.nodes.new("NodeGroupOutput")
        self._connect(value, self._group_out.inputs[name])
        self._layout.place(self._group_out, ((1 + self._layout.deepest) * self.COLUMN, 0.0))

    def image(self, image, vector, *, interpolation="Linear", extension="REPEAT"):
        """An Image Texture node reading ``image`` at ``vector`` (UV); returns its Color as S.

        ``interpolation``: Linear, Closest, Cubic or Smart; ``extension``: REPEAT, EXTEND, CLIP
        or MIRROR (the Image Texture node's own settings).
        """
        node = self.node("ShaderNodeTexImage", [vector], image=image, interpolation=interpolation,
                         extension=extension)
        return self.out(node, "Color")


# Writes into a tree that ensure_group is building: each RNA write of a node location, a socket
# value or a node property updates the whole tree (Blender's node tree update, in time
# proportional to its nodes and sockets), a foreach_set updates nothing. False: each value is
# written through RNA at once, the reference the tests compare the batched builds with.
batch_writes = True

_layouts_building = {}  # tree pointer → _Layout of each tree ensure_group is building


class _Layout:
    """The columns of a tree's nodes (their depth in the graph, which places the nodes read
    them) and, while ``deferred``, their locations, which :meth:`write` sets in one write."""

    def __init__(self, deferred):
        self.deferred = deferred
        self.columns = {}  # node pointer → column
        self.locations = {}  # node pointer → (x, y), while deferred
        self.deepest = 0

    def column_of(self, node):
        return self.columns.get(node.as_pointer(), 0)

    def place(self, node, location, column=None):
        if column is not None:
            self.columns[node.as_pointer()] = column
            self.deepest = max(self.deepest, column)
        if self.deferred:
            self.locations[node.as_pointer()] = location
        else:
            node.location = location

    def location_of(self, node):
        return self.locations.get(node.as_pointer(), tuple(node.location))

    def forget(self, node):
        """Before ``node`` is removed (a new node may take its address)."""
        self.columns.pop(node.as_pointer(), None)
        self.locations.pop(node.as_pointer(), None)

    def write(self, tree):
        """Every deferred location of ``tree``'s nodes in one ``foreach_set``."""
        if not self.locations:
            return
        nodes = tree.nodes
        flat = [0.0] * (2 * len(nodes))
        nodes.foreach_get("location", flat)
        for i, node in enumerate(nodes):
            location = self.locations.get(node.as_pointer())
            if location is not None:
                flat[2 * i:2 * i + 2] = location
        nodes.foreach_set("location", flat)


_FLOAT_SOCKETS = ("VALUE", "VECTOR", "RGBA", "ROTATION")  # default values of floats only


def _set_values(sockets, constants, *, batched):
    """Set the default value of each socket of ``constants`` ((socket, number or tuple) pairs, all
    in the collection ``sockets``): batched, in one ``foreach_set`` over ``sockets`` when all of
    them hold floats, else (or with a value of a length the socket does not take) one by one."""
    if batched and all(socket.type in _FLOAT_SOCKETS for socket in sockets):
        sizes = [1 if socket.type == "VALUE" else len(socket.default_value) for socket in sockets]
        offsets = {}
        offset = 0
        for socket, size in zip(sockets, sizes):
            offsets[socket.as_pointer()] = offset, size
            offset += size
        flat = [0.0] * offset
        sockets.foreach_get("default_value", flat)
        for socket, value in constants:
            start, size = offsets[socket.as_pointer()]
            if size == 1 and not hasattr(value, "__len__"):
                flat[start] = value
            elif size > 1 and not hasattr(value, "__len__"):
                flat[start:start + size] = (value,) * size
            elif len(value) == size:
                flat[start:start + size] = value
            else:
                break
        else:
            sockets.foreach_set("default_value", flat)
            return
    for socket, value in constants:
        if socket.type in ("VECTOR", "RGBA") and not hasattr(value, "__len__"):
            value = (value,) * len(socket.default_value)
        socket.default_value = value


def _set_property(node, key, value, *, batched):
    """``node.key = value``; batched, not when the new node holds that value already (a write
    that changes nothing still updates the tree)."""
    if not batched or getattr(node, key) != value:
        setattr(node, key, value)


def add_socket(tree, name, in_out, socket_type, *, default=None, min_value=None, max_value=None, description=""):
    """A group interface socket (``in_out`` is ``'INPUT'`` or ``'OUTPUT'``)."""
    socket = tree.interface.new_socket(name, in_out=in_out, socket_type=socket_type, description=description)
    if default is not None and hasattr(socket, "default_value"):
        socket.default_value = default
    if min_value is not None and hasattr(socket, "min_value"):
        socket.min_value = min_value
    if max_value is not None and hasattr(socket, "max_value"):
        socket.max_value = max_value
    return socket


def add_param(tree, param):
    """A group input made from a :class:`Param`."""
    description = f"{param.description} ({param.unit})" if param.unit else param.description
    return add_socket(tree, param.name, "INPUT", param.socket_type, default=param.default,
                      min_value=param.min, max_value=param.max, description=description)


def ensure_group(name, options, build):
    """The shader node group ``name`` built by ``build(tree)`` for ``options`` (a JSON-able dict).

    The same options reuse the existing group. Changed options build a new tree, remap every
    user of the old one to it and take over the name, so materials stay linked and no
    "….001" copies remain; if ``build`` fails, the old group is left as it was. Where this
    Blender's Cycles needs the components read as dot products, the signature says so
    (:data:`DOT_COMPONENTS`), so a group built by a Blender that keeps Separate XYZ is rebuilt.
    """
    signature = _signature(options)
    old = bpy.data.node_groups.get(name)
    if old is not None and old.bl_idname == "ShaderNodeTree" and old.get("bumpkit_options") == signature:
        return old
    tree = bpy.data.node_groups.new(name, "ShaderNodeTree")
    pointer = tree.as_pointer()
    layout = _layouts_building[pointer] = _Layout(deferred=batch_writes)
    try:
        build(tree)
        if compat.separate_xyz_holds_unread_outputs():
            _read_components_as_dots(tree, layout)
        layout.write(tree)
        if layout.deferred:
            tree.update_tag()  # the values written by foreach_set: a full update when Blender next updates
    except BaseException:
        bpy.data.node_groups.remove(tree)  # never leave a half-built group behind
        raise
    finally:
        del _layouts_building[pointer]
    tree["bumpkit_options"] = signature
    if old is not None:
        old.user_remap(tree)
        bpy.data.node_groups.remove(old)
    tree.name = name
    return tree


# The signature entry of a group whose Separate XYZ reads became dot products (Cycles before 5.2).
DOT_COMPONENTS = ("components", "dot products")


def _signature(options):
    if compat.separate_xyz_holds_unread_outputs():
        options = {**options, DOT_COMPONENTS[0]: DOT_COMPONENTS[1]}
    return json.dumps(options, sort_keys=True)


def read_saved_components_as_dots():
    """Give every local Bumpkit group of the open file whose Separate XYZ reads a Blender from
    5.2 kept (a file saved there) the dot products this Blender's Cycles needs, in place: the
    tree :func:`ensure_group` builds here for the same options, so nothing else needs a rebuild.
    Before 5.2 only (:func:`compat.separate_xyz_holds_unread_outputs`); returns the groups changed.
    """
    if not compat.separate_xyz_holds_unread_outputs():
        return []
    return [tree for tree in _saved_groups() if _read_saved_as_dots(tree)]


def _read_saved_as_dots(tree):
    """:func:`read_saved_components_as_dots` for the loaded group ``tree``: whether it changed."""
    options = json.loads(tree["bumpkit_options"])
    if not compat.separate_xyz_holds_unread_outputs() or options.get(DOT_COMPONENTS[0]) == DOT_COMPONENTS[1]:
        return False
    _read_components_as_dots(tree, _Layout(deferred=False))  # a loaded tree: each write at once
    tree["bumpkit_options"] = _signature(options)
    return True


# The option of a group whose repeats are Repeat Zones (pom.ensure's repeat_zone, Blender 5.0+),
# and the signature entry of a group of Graph.call built in a graph with zones (its zone_loops).
REPEAT_ZONE_OPTION = "repeat_zone"
ZONE_LOOPS_SIGNATURE = "zone_loops"


def unroll_saved_repeat_zones():
    """Replace each Repeat Zone of the local Bumpkit groups of the open file (saved by Blender
    5.0+) by the Group nodes :meth:`Graph.repeat` builds where shader trees have no zones, in
    place, and drop the zone from the group's options: 4.5 opens such a file but renders its zones
    wrong, without a word. The result is the tree :func:`ensure_group` builds here for the same
    options but for the dot products (:func:`read_saved_components_as_dots`, after this).
    Before 5.0 only (:func:`compat.shader_repeat_zones`); returns the groups changed.
    """
    if compat.shader_repeat_zones():
        return []
    changed = []
    for tree in _saved_groups():
        steps = [node for node in tree.nodes if node.bl_idname == "ShaderNodeGroup" and
                 node.get(ZONE_ITERATIONS) is not None]
        if not steps:
            continue
        graph = Graph(tree)
        for node in steps:
            graph._unroll_zone(node)
        options = json.loads(tree["bumpkit_options"])
        options.pop(REPEAT_ZONE_OPTION, None)
        options.pop(ZONE_LOOPS_SIGNATURE, None)
        tree["bumpkit_options"] = json.dumps(options, sort_keys=True)
        changed.append(tree)
    return changed


def _saved_groups():
    """The local Bumpkit groups of the open file (a list: loading may add groups)."""
    return [tree for tree in bpy.data.node_groups if tree.bl_idname == "ShaderNodeTree" and tree.library is None
            and isinstance(tree.get("bumpkit_options"), str)]


_UNIT_AXES = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))


def _read_components_as_dots(tree, layout):
    """Replace each Separate XYZ of ``tree`` that has an unread output by a Vector Math dot
    product with the unit axis per read component: the same value for a finite vector, and no
    output that holds Cycles' stack (``compat.separate_xyz_holds_unread_outputs``). ``layout``:
    the tree's, the dots go where their Separate XYZ was."""
    for node in [n for n in tree.nodes if n.bl_idname == "ShaderNodeSeparateXYZ"]:
        read = [i for i, socket in enumerate(node.outputs) if socket.is_linked]
        if len(read) == 3 or not node.inputs[0].is_linked:
            continue
        vector = node.inputs[0].links[0].from_socket
        location = layout.location_of(node)
        for i in read:
            dot = tree.nodes.new("ShaderNodeVectorMath")
            dot.operation = "DOT_PRODUCT"
            layout.place(dot, location)
            _set_values(dot.inputs, [(dot.inputs[1], _UNIT_AXES[i])], batched=layout.deferred)
            tree.links.new(vector, dot.inputs[0])
            for link in list(node.outputs[i].links):
                tree.links.new(dot.outputs["Value"], link.to_socket)
        layout.forget(node)
        tree.nodes.remove(node)


@dataclass(frozen=True)
class Technique:
    """What a builder module states about its node group. With the module's functions
    ``build(tree, …)`` (fill a tree), ``ensure(…, name=None)`` (the group for these options,
    reused or rebuilt in place) and ``node(tree, group, …)`` (a Group node of it in a material)
    it is the protocol every technique module follows; the asset catalog lists the modules.

    ``version`` is part of every group's reuse signature (:meth:`ensure`): raise it whenever
    the graph built for the same options changes, so groups saved in older files are rebuilt.
    """

    key: str
    group_name: str
    version: int
    parameters: tuple = ()

    def ensure(self, options, build, name=None):
        """:func:`ensure_group` with this technique's key and version in the signature, also in
        that of every group :meth:`Graph.call` and :meth:`Graph.repeat` build for it."""
        signature = {"technique": self.key, "version": self.version, **options}

        def build_versioned(tree):
            _techniques_building.append({"technique": self.key, "version": self.version})
            try:
                build(tree)
            finally:
                _techniques_building.pop()

        return ensure_group(name or self.group_name, signature, build_versioned)


# The technique whose group is being built (innermost last): its version names the groups of
# Graph.call and Graph.repeat, so a new version never reuses a step group a saved file holds.
_techniques_building = []


def group_node(tree, group, uv=None, **inputs):
    """A Group node of ``group`` in material ``tree``; ``uv`` a socket for its "UV" input, if it
    has one (default: the UV of a Texture Coordinate node); ``inputs`` socket name → value to set."""
    node = tree.nodes.new("ShaderNodeGroup")
    node.node_tree = group
    if "UV" in node.inputs:
        if uv is None:
            uv = tree.nodes.new("ShaderNodeTexCoord").outputs["UV"]
        tree.links.new(uv, node.inputs["UV"])
    for key, value in inputs.items():
        if key not in node.inputs:
            raise ValueError(f"value {key!r}: not an input of this group ({', '.join(s.name for s in node.inputs)})")
        socket = node.inputs[key]
        socket.default_value = (*value, 1.0) if socket.type == "RGBA" and len(value) == 3 else value
    return node


def aov_output(tree, socket, name):
    """Write ``socket`` into the AOV ``name`` (a colour AOV for vectors and colours, else value)."""
    node = tree.nodes.new("ShaderNodeOutputAOV")
    node.aov_name = name
    target = "Value" if socket.type == "VALUE" else "Color"
    tree.links.new(socket, node.inputs[target])
    return node


INLINE_TAG = "bumpkit_inline"  # on the groups of Graph.call and Graph.repeat: nodes of their user
ZONE_ITERATIONS = "bumpkit_zone_iterations"  # on the step's Group node in a Repeat Zone: its iterations
ZONE_ITEM_TYPES = {"NodeSocketFloat": "FLOAT", "NodeSocketVector": "VECTOR"}  # interface socket → zone item


def _socket_type(value):
    if isinstance(value, S):
        return "NodeSocketVector" if value.is_vector else "NodeSocketFloat"
    return "NodeSocketVector" if hasattr(value, "__len__") else "NodeSocketFloat"


def _powers_of_two(number):
    return [1 << bit for bit in range(number.bit_length()) if number >> bit & 1]


def _function_group(name, options, body, kinds, zone_loops=()):
    """The group of ``body`` with inputs named and typed by ``kinds`` (name → socket type), whose
    graph calls the step groups named in ``zone_loops`` in Repeat Zones (:attr:`Graph.zone_loops`)."""
    signature = {"options": options, "inputs": list(kinds.items()),
                 "technique": _techniques_building[-1] if _techniques_building else None,
                 **({ZONE_LOOPS_SIGNATURE: sorted(zone_loops)} if zone_loops else {})}
    digest = hashlib.sha1(json.dumps(signature, sort_keys=True).encode()).hexdigest()[:8]

    def build(tree):
        for key, socket_type in kinds.items():
            add_socket(tree, key, "INPUT", socket_type)
        g = Graph(tree)
        g.zone_loops |= set(zone_loops)
        result = body(g, {key: g.input(key) for key in kinds})
        result = {key: g._socket_value(value) for key, value in result.items()}
        for key, value in result.items():
            add_socket(tree, key, "OUTPUT", _socket_type(value))
        for key, value in result.items():
            g.output(key, value)
        tree[INLINE_TAG] = 1

    return ensure_group(f"{name} {digest}", signature, build)


def _repeated_group(step, times):
    """``step`` applied ``times`` (a power of two) times: two groups of ``times / 2`` in a row."""
    if times == 1:
        return step

    def build(tree):
        half = _repeated_group(step, times // 2)
        for item in step.interface.items_tree:
            add_socket(tree, item.name, item.in_out, item.socket_type)
        g = Graph(tree)
        inputs = {item.name: g.input(item.name) for item in step.interface.items_tree if item.in_out == "INPUT"}
        first = g.node("ShaderNodeGroup", inputs, node_tree=half)
        carried = {socket.name: g.out(first, socket.name) for socket in first.outputs if socket.name in inputs}
        second = g.node("ShaderNodeGroup", {**inputs, **carried}, node_tree=half)
        for item in step.interface.items_tree:
            if item.in_out == "OUTPUT":
                g.output(item.name, g.out(second, item.name))
        tree[INLINE_TAG] = 1

    return ensure_group(f"{step.name} ×{times}", {"step": step.name, "step_options": step["bumpkit_options"],
                                                  "times": times}, build)


def called_groups(tree):
    """The groups the Group nodes of ``tree`` use, seen through those of :meth:`Graph.call` and
    :meth:`Graph.repeat`."""
    called = set()
    for node in tree.nodes:
        inner = node.node_tree if node.bl_idname == "ShaderNodeGroup" else None
        if inner is not None:
            called |= called_groups(inner) if inner.get(INLINE_TAG) else {inner}
    return called


def count_nodes(tree, *, recursive=True):
    """Number of nodes by ``bl_idname`` (frames and reroutes included), inside nested groups too.

    The groups of :meth:`Graph.call` and :meth:`Graph.repeat` count as the nodes they hold, at
    each use (their group nodes and Group Input/Output nodes are not counted), also with
    ``recursive=False``: the same figures as built flat, which is what a render compiles; the
    step in a Repeat Zone counts once per iteration (Cycles unrolls the zone).
    """
    counts = {}

    def add(more):
        for key, value in more.items():
            counts[key] = counts.get(key, 0) + value

    for node in tree.nodes:
        inner = node.node_tree if node.bl_idname == "ShaderNodeGroup" else None
        if inner is not None and inner.get(INLINE_TAG):
            inside = count_nodes(inner, recursive=recursive)
            add({key: value * node.get(ZONE_ITERATIONS, 1) for key, value in inside.items()})
            continue
        if tree.get(INLINE_TAG) and node.bl_idname in ("NodeGroupInput", "NodeGroupOutput"):
            continue
        counts[node.bl_idname] = counts.get(node.bl_idname, 0) + 1
        if recursive and inner is not None:
            add(count_nodes(inner))
    return counts
