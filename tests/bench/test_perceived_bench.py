"""``kejia-arm bench planning --perceived only``: the perceived world's costs beside the modelled scene's, in
one small run (its figures' consistency, not their values: speed is measured, never tested), and its refusals."""

from __future__ import annotations

import json

import pytest

from kejia_arm.cli import main


def test_the_perceived_costs_are_reported(capsys) -> None:
    argv = ["bench", "--json", "planning", "--perceived", "only", "--perceived-scenes", "table_pick",
            "--perceived-voxels", "0.02", "--repeats", "1", "--quiet"]
    assert main(argv) == 0, capsys.readouterr().err
    data = json.loads(capsys.readouterr().out)["benchmarks"]["planning"]
    assert data["scenes"] == {} and "kernel" not in data  # only the perceived part ran
    [row] = data["perceived"]["problems"]
    assert row["status"] == "ok" and row["scene"] == "table_pick" and row["voxel"] == 0.02
    w, c, v = row["world"], row["check"], row["one_view"]
    assert w["points_kept"] >= w["points_in_grid"] > 0 and w["blocking_voxels"] > 0 and w["boxes"] > 0
    assert c["environment_objects"]["perceived"] > c["environment_objects"]["modelled"]
    for field in ("single", "single_cpu", "batch64", "single_free", "kernel_only"):
        m, p = c["s_per_config"]["modelled"][field], c["s_per_config"]["perceived"][field]
        assert m > 0 and p > 0
        assert c["ratio_perceived_over_modelled"][field] == pytest.approx(p / m, rel=1e-12)
    assert 0 < c["free_in_both"] <= c["configs"]
    for part in ("render_s", "noise_s", "build_s", "build_cpu_s", "collision_model_s", "renderer_construction_s"):
        assert v[part] > 0
    assert v["view_to_world_s"] == pytest.approx(v["build_s"] + v["collision_model_s"], rel=1e-12)
    from kejia_arm.control.camera import intrinsics
    from kejia_arm.control.scenario import load_scenario

    K = intrinsics(load_scenario().camera)
    assert v["pixels"] == K.width * K.height and 0 < v["points_kept"] <= v["pixels"]
    assert isinstance(v["boxes"], int) and v["boxes"] > 0  # the one view's obstacles (the support box left out)


@pytest.mark.parametrize(
    "opts, code, needle",
    [
        (["--perceived-voxels", "0.5"], 1, "--perceived-voxels"),
        (["--perceived-voxels", "two"], 1, "--perceived-voxels"),
        (["--perceived-scenes", "nowhere"], 1, "--perceived-scenes"),
        (["--perceived-obstacles", "40"], 2, "--perceived-obstacles"),
        (["--perceived", "sometimes"], 2, "--perceived"),
    ],
)
def test_bad_perceived_options_are_refused(opts, code, needle, capsys) -> None:
    assert main(["bench", "planning", "--perceived", "only", "--quiet", *opts]) == code
    err = capsys.readouterr().err
    assert needle in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err
