"""Pictures of the perceived world: the cell meshes against the voxels they stand for, the tool path
against an independent FK, and - on a perceived pick (table_pick, seed 2, 5 unmodelled obstacles) - the
Meshcat scene (asked through Meshcat's own ``HasPath``) and the ``--plot-dir`` PNGs (decoded)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from kejia_arm.control.perceived_display import (
    PLAN_PATH,
    WORLD_PATH,
    cell_mesh,
    joint_line_samples,
    point_colors,
    tool_paths,
)
from kejia_arm.planning.world.perceived import GridSpec, PerceivedWorld
from kejia_arm.system.kinematics.dh import fk_numpy, nominal

PICK = ["world=perceived", "unmodelled_obstacles=5", "seed=2", "task.placement.randomize=true"]


def _world(mask: np.ndarray, grid: GridSpec) -> PerceivedWorld:
    z = np.zeros(mask.shape, dtype=bool)
    return PerceivedWorld(grid, mask, z, z, True, np.zeros((0, 3)), 0, 0)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_cell_mesh_is_the_cells(seed: int) -> None:
    """A seeded random mask: the mesh's closed boxes hold every True cell's centre once and no False one's,
    and its volume (divergence theorem over the triangles: positive, so the faces point outward) is the
    cells' count times a voxel's volume."""
    rng = np.random.default_rng(seed)
    grid = GridSpec((-0.3, 0.1, 0.2), (0.1, 0.4, 0.5), 0.025)
    mask = rng.random(grid.shape) < 0.3
    verts, faces = cell_mesh(_world(mask, grid), mask)
    assert verts.shape[0] % 8 == 0 and faces.shape == (12 * verts.shape[0] // 8, 3)
    boxes = verts.reshape(-1, 8, 3)
    lo, hi = boxes.min(axis=1), boxes.max(axis=1)
    c = grid.centres().reshape(-1, 3)
    inside = np.sum(np.all((c[:, None, :] > lo[None]) & (c[:, None, :] < hi[None]), axis=-1), axis=1)
    np.testing.assert_array_equal(inside, mask.reshape(-1).astype(int))
    v0, v1, v2 = verts[faces[:, 0]], verts[faces[:, 1]], verts[faces[:, 2]]
    volume = np.einsum("ij,ij->i", v0, np.cross(v1, v2)).sum() / 6.0
    assert volume == pytest.approx(mask.sum() * grid.voxel**3, rel=1e-9)


def test_the_tool_path_follows_the_joint_lines() -> None:
    """Samples of a joint path: the waypoints are among them, no joint moves more than the step between two,
    and the drawn points are the tool origin by the numpy FK (independent of the compiled one) in W."""
    from types import SimpleNamespace

    rng = np.random.default_rng(4)
    P = np.radians([10, 40, -140, 170, 80, 5]) + rng.uniform(-0.4, 0.4, size=(4, 6))
    Q = joint_line_samples(P, 0.02)
    assert np.abs(np.diff(Q, axis=0)).max() <= 0.02 + 1e-12
    for q in P:
        assert np.min(np.abs(Q - q).max(axis=1)) < 1e-12
    X_WB = np.eye(4)
    X_WB[:3, 3] = [0.1, -0.2, 0.9]
    X_WB[:3, :3] = [[0, -1, 0], [1, 0, 0], [0, 0, 1]]
    params = nominal()
    [(name, p)] = tool_paths([SimpleNamespace(name="move", path=P)], params, X_WB)
    ref = np.array([(X_WB @ fk_numpy(params, q))[:3, 3] for q in Q])
    assert name == "move"
    np.testing.assert_allclose(p, ref, atol=1e-12)


@pytest.fixture(scope="module")
def perceived_pick():
    """The perceived pick prepared (perceived, planned, timed) with a Meshcat to draw into."""
    from kejia_arm.control.pick_task import prepare_pick
    from kejia_arm.control.recording import start_meshcat
    from kejia_arm.control.scenario import apply_overrides, load_scenario

    sc = apply_overrides(load_scenario(), PICK)
    meshcat = start_meshcat()
    prep = prepare_pick(sc, meshcat=meshcat)
    return sc, prep, meshcat


def test_meshcat_holds_the_cloud_the_cells_and_the_path(perceived_pick) -> None:
    sc, prep, meshcat = perceived_pick
    assert prep.status is None, prep.message  # planned (the path is drawn only for a plan)
    w = prep.perceived.world
    assert w.occupied.any() and w.unseen.any()
    for name in ("cloud", "occupied", "unseen"):
        assert meshcat.HasPath(f"{WORLD_PATH}/{name}"), name
    for k, s in enumerate(prep.plan.segments):
        assert meshcat.HasPath(f"{PLAN_PATH}/{k:02d}_{s.name}"), s.name
    assert not meshcat.HasPath(f"{PLAN_PATH}/{len(prep.plan.segments):02d}_none")
    # the cloud is coloured by view: one colour per view that kept points (the palette repeats after its length)
    from kejia_arm.control.perceived_display import VIEW_COLORS

    views = np.unique(w.point_view)
    colours = len(np.unique(point_colors(w), axis=0))
    assert len(views) == len(prep.perceived.views) and colours == min(len(views), len(VIEW_COLORS))


def _decoded(path: Path) -> np.ndarray:
    from PIL import Image

    with Image.open(path) as im:
        return np.asarray(im.convert("RGB"), dtype=float)


def test_the_pictures_are_drawn(perceived_pick, tmp_path: Path) -> None:
    """The two PNGs of the perceived world: decoded, at least 800 x 400 pixels, not one colour, and with
    the cells' orange (occupied) and grey (unseen) and some of the points' view colours in them."""
    from kejia_arm.commands.pick import PERCEIVED_PLOT_FILES, perceived_plots

    sc, prep, _ = perceived_pick
    files = perceived_plots(prep, sc.pick_plan_settings().params, str(tmp_path / "new"))
    assert [Path(f).name for f in files] == list(PERCEIVED_PLOT_FILES)
    cloud, cells = (_decoded(Path(f)) for f in files)
    for img in (cloud, cells):
        assert img.shape[0] >= 400 and img.shape[1] >= 800
        assert len(np.unique(img.reshape(-1, 3), axis=0)) > 50 and img.std() > 5.0
    orange = np.all(np.abs(cells - [255, 127, 14]) <= 3, axis=-1).sum()  # matplotlib's tab:orange
    grey = np.all(np.abs(cells - 0.72 * 255) <= 2, axis=-1).sum()
    assert orange > 500 and grey > 100
    first_view = np.all(np.abs(cloud - np.array([0.12, 0.47, 0.71]) * 255) <= 3, axis=-1).sum()
    assert first_view > 20


def test_the_pick_writes_the_pictures_and_refuses_to_overwrite(tmp_path: Path, capsys) -> None:
    """``kejia-arm pick`` with ``world: perceived`` and ``--plot-dir`` (a folder that does not exist yet)
    writes the perceived world's PNGs; run again without ``--force`` it refuses before the run and leaves
    the files as they were."""
    from kejia_arm.cli import main
    from kejia_arm.commands.pick import PERCEIVED_PLOT_FILES

    out = tmp_path / "plots" / "perceived"
    argv = ["pick", "--json", "--quiet", "--plot-dir", str(out)] + [a for s in PICK for a in ("--set", s)]
    assert main(argv) == 0, capsys.readouterr().err
    data = json.loads(capsys.readouterr().out)
    for name in PERCEIVED_PLOT_FILES:
        assert str(out / name) in data["files"]
        assert _decoded(out / name).shape[0] >= 400
    for f in out.iterdir():  # only the perceived world's pictures left: they alone can refuse the run
        if f.name not in PERCEIVED_PLOT_FILES:
            f.unlink()
    before = {n: (out / n).read_bytes() for n in PERCEIVED_PLOT_FILES}
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert PERCEIVED_PLOT_FILES[0] in err and "--force" in err and len(err.strip().splitlines()) == 1
    assert {n: (out / n).read_bytes() for n in PERCEIVED_PLOT_FILES} == before
    assert sorted(f.name for f in out.iterdir()) == sorted(PERCEIVED_PLOT_FILES)  # refused before the run
