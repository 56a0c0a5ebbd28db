# SPDX-License-Identifier: GPL-3.0-or-later
"""Build time of the traced node groups: how long the sidebar waits after an option change.

Rows (backend "nodes"):

- ``pom group``: the POM group alone (secant refinement, 4-neighbour normals, the demo
  height) built from nothing for 8, 32, 64 and 128 steps; ``seconds`` is that cold build,
  ``rebuild_seconds`` the build after Max Steps changed from half the count (what a slider
  drag ends in), ``nodes`` the nodes a render compiles (nested groups expanded at each use)
  and ``built_nodes`` the nodes the build created (each group once).
- ``parallax from image`` and ``brick wall``: the sidebar generator applied with its defaults
  (and the row's ``settings``), then one option set as the sidebar sets it (the property's update
  rebuilds the material, as it does once a sidebar change settles); ``seconds`` is that rebuild.
  Before each change the Bumpkit data nothing uses is removed (a file saved and opened again
  holds none), so the change builds every group it needs, as the first change to a value
  does. The brick wall's Max Steps rows trace by steps (its default, exact bricks, takes none).

Target: every rebuild ≤ 1 s, a 128-step group included. The plot shows nodes against seconds.
"""

import time

from . import figure, markdown_table

ERROR_METRIC = "nodes"
RESOLUTION = None

POM_STEPS = (8, 32, 64, 128)
QUICK_POM_STEPS = (8, 32, 64)
STEPS_TRACING = {"Tracing": "STEPS"}
GENERATOR_CHANGES = (("parallax", "Max Steps", 64, {}), ("parallax", "Max Steps", 128, {}),
                     ("parallax", "Shadows", True, {}), ("brick_wall", "Max Steps", 128, STEPS_TRACING),
                     ("brick_wall", "Max Steps", 256, STEPS_TRACING),
                     ("brick_wall", "Shadow Steps", 64, {}))  # (generator, option, new value, settings before)
QUICK_GENERATOR_CHANGES = (("parallax", "Max Steps", 128, {}), ("brick_wall", "Shadow Steps", 64, {}))
POM_OPTIONS = dict(refinement="secant", refine_steps=4, normal_scheme=4)


def _groups_in_use(tree, seen=None):
    """``tree`` and every group nested in it, each once."""
    seen = {} if seen is None else seen
    seen[tree.name] = tree
    for node in tree.nodes:
        inner = getattr(node, "node_tree", None)
        if node.bl_idname == "ShaderNodeGroup" and inner is not None and inner.name not in seen:
            _groups_in_use(inner, seen)
    return seen


def node_figures(tree, *, skip=()):
    """``(nodes, built_nodes)`` of a group or material tree: nodes a render compiles (nested
    groups counted at each use) and nodes stored (each group once), without the groups named in
    ``skip`` (sources made before the build)."""
    from ...node_groups.graph import count_nodes

    compiled = sum(count_nodes(tree).values())
    stored = sum(len(group.nodes) for name, group in _groups_in_use(tree).items() if name not in skip)
    return compiled, stored


def _median(values):
    ordered = sorted(values)
    return ordered[len(ordered) // 2]


def _remove_groups_except(keep):
    import bpy

    for group in [g for g in bpy.data.node_groups if g.name not in keep]:
        bpy.data.node_groups.remove(group)


def pom_rows(steps_list, repeat):
    from .. import render
    from ...node_groups import pom as builder
    from . import row

    render.reset()
    height = builder.demo_height_group()
    keep = {height.name}
    for steps in steps_list:
        cold, warm = [], []
        for _ in range(repeat):
            _remove_groups_except(keep)
            start = time.perf_counter()
            group = builder.ensure_pom_group(height, max_steps=steps, **POM_OPTIONS)
            cold.append(time.perf_counter() - start)
            builder.ensure_pom_group(height, max_steps=max(1, steps // 2), **POM_OPTIONS)
            start = time.perf_counter()
            group = builder.ensure_pom_group(height, max_steps=steps, **POM_OPTIONS)
            warm.append(time.perf_counter() - start)
        nodes, built = node_figures(group, skip=keep)
        yield row("nodes", "pom group", {"steps": steps, **POM_OPTIONS},
                  {"nodes": nodes, "built_nodes": built, "rebuild_seconds": _median(warm)}, _median(cold))
    _remove_groups_except(set())


def generator_rows(changes, repeat):
    import bumpkit
    from .. import generators as gen
    from .. import render
    from . import row

    bumpkit.register()
    try:
        for key, option, value, before in changes:
            render.reset()
            material, _ = gen.apply([render.uv_plane(size=2.0)], key)
            generator = gen.get(key)
            settings, name = getattr(material.bumpkit, key), gen.identifier(option)
            for other, setting in before.items():
                setattr(settings, gen.identifier(other), setting)
            default = generator.defaults()[option]
            times = []
            for _ in range(repeat):
                setattr(settings, name, default)
                gen.remove_unused()
                start = time.perf_counter()
                setattr(settings, name, value)  # the property update rebuilds, as in the sidebar
                times.append(time.perf_counter() - start)
            if material.bumpkit.problem:
                raise RuntimeError(f"{key}: {material.bumpkit.problem}")
            nodes, built = node_figures(material.node_tree)
            yield row("nodes", generator.label.lower(), {"option": option, "value": value, "from": default,
                                                         **({"settings": before} if before else {})},
                      {"nodes": nodes, "built_nodes": built}, _median(times))
    finally:
        bumpkit.unregister()
        render.reset()


def rows(quick):
    if quick:
        yield from pom_rows(QUICK_POM_STEPS, repeat=1)
        yield from generator_rows(QUICK_GENERATOR_CHANGES, repeat=1)
    else:
        yield from pom_rows(POM_STEPS, repeat=3)
        yield from generator_rows(GENERATOR_CHANGES, repeat=3)


def _change(r):
    p = r["params"]
    if r["variant"] == "pom group":
        return f'POM group, {p["steps"]} steps: from nothing / from {max(1, p["steps"] // 2)} steps'
    settings = "".join(f' ({option} {_setting(value).lower()})' for option, value in p.get("settings", {}).items())
    return f'{r["variant"]}{settings}, {p["option"]} {_setting(p["from"])} → {_setting(p["value"])}'


def _setting(value):
    return ("on" if value else "off") if isinstance(value, bool) else str(value)


def readme_tables(report):
    """{name: markdown table} of the README (block ``bench:build-NAME``), from a report of this bench."""
    lines = []
    for r in report["rows"]:
        m = r["metrics"]
        rebuild = f' / {figure(m["rebuild_seconds"])}' if "rebuild_seconds" in m else ""
        lines.append([_change(r), figure(r["seconds"]) + rebuild, str(m["nodes"]), str(m["built_nodes"])])
    return {"rebuilds": markdown_table(["build", "seconds", "nodes compiled", "nodes stored"], lines)}
