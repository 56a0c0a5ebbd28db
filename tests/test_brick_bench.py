# SPDX-License-Identifier: GPL-3.0-or-later
"""The brick artefact study (bench `brick`) on a tiny grid: the metrics see the thesis' artefact."""

import numpy as np
import pytest

from bumpkit.addon.bench import brick as bench


def test_study_rows_measure_the_hard_edge_artefact_and_soft_edges_remove_it():
    rows = list(bench.study((0.0, 2.0), (8, 32), (60.0,), resolution=(48, 48), cuts=256, nodes_steps=(8,),
                            baked=None, nodes_refined=("secant",)))
    by = {(r["backend"], r["params"]["edge_softness_texels"], r["params"]["steps"]): r["metrics"] for r in rows
          if r["params"].get("refinement", "pom") == "pom"}
    refined = {(r["backend"], r["params"]["refinement"], r["params"]["edge_softness_texels"], r["params"]["steps"]):
               r["metrics"] for r in rows if r["backend"] != "truth"}
    assert {r["backend"] for r in rows} == {"truth", "numpy", "nodes"}
    assert {key[1] for key in refined} == {*bench.REFINEMENTS, "exact"}
    for metrics in by.values():
        assert metrics["nan_pixels"] == 0 and {bench.ERROR_METRIC, "wrong_pixels_pct"} <= set(metrics)
    # the node tracer and the numpy tracer see the same brick: the same metrics, each refinement too
    assert refined[("nodes", "secant", 0.0, 8)] == pytest.approx(refined[("numpy", "secant", 0.0, 8)], abs=0.5)
    for softness in (0.0, 2.0):
        nodes, numpy_ = by[("nodes", softness, 8)], by[("numpy", softness, 8)]
        assert abs(nodes["wrong_pixels_pct"] - numpy_["wrong_pixels_pct"]) < 0.5
        assert abs(nodes["uv_error_texels_p95"] - numpy_["uv_error_texels_p95"]) < 0.05
    hard, soft = by[("numpy", 0.0, 32)], by[("numpy", 2.0, 32)]
    assert hard["wrong_pixels_pct"] > 3 * soft["wrong_pixels_pct"] and hard["wrong_pixels_pct"] > 2.0
    assert by[("numpy", 2.0, 32)]["uv_error_texels_p95"] < by[("numpy", 2.0, 8)]["uv_error_texels_p95"]
    # hard edges: the wrong labels are side walls, whatever the refinement; soft edges have none
    for refinement in ("pom", "binary", "secant"):
        hard = refined[("numpy", refinement, 0.0, 32)]
        assert hard["side_wall_wrong_pct"] > 10 * hard["other_wrong_pct"] and hard["side_wall_wrong_pct"] > 2.0
        assert hard["wrong_pixels_pct"] == pytest.approx(hard["side_wall_wrong_pct"] + hard["other_wrong_pct"])
    assert refined[("numpy", "secant", 2.0, 32)]["side_wall_wrong_pct"] == 0.0
    # the exact tracer (hard edges only) shows the side walls
    exact = refined[("numpy", "exact", 0.0, bench.EXACT_CELL_STEPS)]
    assert exact["side_wall_wrong_pct"] < refined[("numpy", "secant", 0.0, 32)]["side_wall_wrong_pct"] / 3  # the coarse mesh's walls are ramps
    assert ("numpy", "exact", 2.0, bench.EXACT_CELL_STEPS) not in refined


def test_metrics_count_label_changes_and_nan():
    values = bench.brick_values(0.0)
    uv = np.float32([[0.05, 0.05], [0.24, 0.05], [0.5, 0.5]])  # brick, mortar (fx ≥ 0.875), brick
    shifted = uv.copy()
    shifted[0] += np.float32([1 / 256, 0.0])  # one texel, same brick
    shifted[2] = np.nan
    metrics = bench.metrics(shifted, uv, values)
    assert metrics["nan_pixels"] == 1
    assert np.isclose(metrics["wrong_pixels_pct"], 100 / 3)
    assert metrics["side_wall_wrong_pct"] == 0.0 and np.isclose(metrics["other_wrong_pct"], 100 / 3)
    assert bench.labels(uv[:2], **values).tolist() == [0.0, -1.0]


@pytest.mark.slow
def test_instruction_cases_cut_the_walls_cycles_tree_where_they_say(addon, monkeypatch):
    """The callgrind measure's cases (``bench.brick_instructions``) build the sidebar wall's Cycles tree
    cut at the named place; an unknown case is refused by name."""
    from bumpkit.addon.bench import brick_instructions as instructions, cost

    monkeypatch.setattr(cost, "_registered", [True])  # the fixture registered the add-on
    plane = cost._scene((8, 8))
    built = {case: instructions.build(case, plane) for case in instructions.CASES}

    def surface(case):  # the node feeding the Cycles (or the only) Material Output
        outputs = [n for n in built[case].node_tree.nodes if n.bl_idname == "ShaderNodeOutputMaterial"]
        output = next((n for n in outputs if n.target == "CYCLES"), outputs[0])
        return output.inputs["Surface"].links[0].from_node

    def plain(node):
        return node.bl_idname == "ShaderNodeBsdfPrincipled" and not any(s.is_linked for s in node.inputs)

    assert plain(surface("principled")) and not plain(surface("untraced"))
    assert surface("stop0").bl_idname == "ShaderNodeBsdfPrincipled" and not plain(surface("stop0"))
    tree, first = surface("wall"), surface("stop0_test")
    assert tree.bl_idname == first.bl_idname == "ShaderNodeMixShader"
    assert first.inputs[0].links[0].from_socket.name == "Quick 0" and plain(first.inputs[2].links[0].from_node)
    exact = surface("stop0_exact").inputs[2].links[0].from_node
    assert exact.inputs[0].links[0].from_socket.name == "Go 0" and plain(exact.inputs[2].links[0].from_node)
    second = surface("stops01_test").inputs[2].links[0].from_node.inputs[2].links[0].from_node
    assert second.inputs[0].links[0].from_socket.name == "Go 1" and plain(second.inputs[2].links[0].from_node)
    assert not plain(tree.inputs[2].links[0].from_node.inputs[2].links[0].from_node)
    chain = built["chain"].node_tree
    eevee = next(n for n in chain.nodes if n.bl_idname == "ShaderNodeOutputMaterial" and n.target == "EEVEE")
    assert surface("chain") == eevee.inputs["Surface"].links[0].from_node
    assert len({material.name for material in built.values()}) == len(built)
    with pytest.raises(ValueError, match="--cases: nothing unknown; allowed are principled"):
        instructions.measure(["nothing"])
