"""The gripper controller (Drake primitives) against the force law written out per finger."""

from __future__ import annotations

import numpy as np

from kejia_arm.control.gripper import D_SYM, K_SYM, make_gripper_controller

KP, KD, CAP = 2000.0, 15.0, 40.0


def _law(x: np.ndarray, w_ref: float, limit: float) -> tuple[np.ndarray, float, float]:
    """(finger forces, opening, grip force) of the module docstring's law, scalar by scalar."""
    f_max = min(max(limit, 0.0), CAP)
    w, wd = 0.5 * (x[0] + x[1]), 0.5 * (x[2] + x[3])
    f = min(max(KP * (w_ref - w) - KD * wd, -f_max), f_max)
    f_sym = -K_SYM * 0.5 * (x[0] - x[1]) - D_SYM * 0.5 * (x[2] - x[3])
    return np.array([f + f_sym, f - f_sym]), w, -f


def test_the_primitive_law_equals_the_written_out_law(rng: np.random.Generator) -> None:
    """Seeded finger states, references and force limits (negative and above the cap included, saturated and
    not): the diagram's three outputs equal the law's to 1e-9 N (the clip by ramps rounds differently)."""
    g = make_gripper_controller(KP, KD, CAP, 0.05, 0.003, 0.035)
    ctx = g.CreateDefaultContext()
    saturated = 0
    for _ in range(200):
        x = np.r_[rng.uniform(0.0, 0.04, 2), rng.uniform(-0.2, 0.2, 2)]
        w_ref = float(rng.uniform(0.0, 0.04))
        limit = float(rng.choice([rng.uniform(-5, 0), rng.uniform(0, 60), 20.0]))
        g.GetInputPort("finger_state").FixValue(ctx, x)
        g.GetInputPort("position_commanded").FixValue(ctx, [w_ref])
        g.GetInputPort("force_limit").FixValue(ctx, [limit])
        ctx.SetDiscreteState(np.array([w_ref]))  # the slewed reference, the diagram's one state
        forces, opening, grip = _law(x, w_ref, limit)
        np.testing.assert_allclose(g.GetOutputPort("finger_force").Eval(ctx), forces, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(g.GetOutputPort("opening").Eval(ctx), [opening], rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(g.GetOutputPort("grip_force").Eval(ctx), [grip], rtol=1e-12, atol=1e-9)
        saturated += abs(grip) == min(max(limit, 0.0), CAP)
    assert 20 < saturated < 180  # both branches of the clip were exercised


def test_the_reference_slews_to_the_clipped_command() -> None:
    """From 35 mm, commanded -1 cm (clipped to 0): the reference falls by speed x period a tick, then holds 0."""
    g = make_gripper_controller(KP, KD, CAP, 0.05, 0.003, 0.035)
    ctx = g.CreateDefaultContext()
    g.GetInputPort("finger_state").FixValue(ctx, np.zeros(4))
    g.GetInputPort("position_commanded").FixValue(ctx, [-0.01])
    g.GetInputPort("force_limit").FixValue(ctx, [20.0])
    from pydrake.systems.analysis import Simulator

    sim = Simulator(g, ctx)
    seen = []
    for k in range(1, 300):
        sim.AdvanceTo(k * 0.003 + 1e-9)
        seen.append(float(ctx.get_discrete_state_vector().value()[0]))
    expected = np.maximum(0.035 - 0.05 * 0.003 * np.arange(2, 301), 0.0)
    np.testing.assert_allclose(seen, expected[: len(seen)], atol=1e-12)
