"""The station: the port contract, torque saturation, the gripper force limit, and the controller."""

from __future__ import annotations

import numpy as np
import pytest

from kejia_arm.control import ports
from kejia_arm.control.controllers import gains, make_control_plant, make_controlled_arm
from kejia_arm.control.scenario import default_scenario, load_scenario
from kejia_arm.control.station import check_station_ports, make_station, station_plant
from kejia_arm.errors import ScenarioError
from kejia_arm.system.kinematics.dh import HOME_Q


def test_station_exports_exactly_the_contract_ports() -> None:
    st = make_station(default_scenario())
    check_station_ports(st)
    n_out = len(ports.OUTPUTS) + len(ports.CAMERA_OUTPUTS)  # the default scenario has a camera
    assert st.num_input_ports() == len(ports.INPUTS) and st.num_output_ports() == n_out
    sc = default_scenario()
    sc.camera.enabled = False
    st = make_station(sc)
    check_station_ports(st)
    assert st.num_output_ports() == len(ports.OUTPUTS)


def test_torque_is_saturated_at_urdf_effort_limits() -> None:
    st = make_station(default_scenario())
    ctx = st.CreateDefaultContext()
    cmd = np.array([100.0, -100.0, 5.0, 50.0, -50.0, 1.0])
    st.GetInputPort(ports.ARM_TORQUE_COMMANDED).FixValue(ctx, cmd)
    st.GetInputPort(ports.GRIPPER_POSITION_COMMANDED).FixValue(ctx, [0.02])
    st.GetInputPort(ports.GRIPPER_FORCE_LIMIT).FixValue(ctx, [10.0])
    tau = st.GetOutputPort(ports.ARM_TORQUE_MEASURED).Eval(ctx)
    np.testing.assert_allclose(tau, [28.0, -28.0, 5.0, 11.0, -11.0, 1.0])


def test_control_plant_has_reflected_inertia_and_welded_fingers() -> None:
    sc = default_scenario()
    p = make_control_plant(sc)
    assert p.num_positions() == 6
    c = p.CreateDefaultContext()
    p.SetPositions(c, HOME_Q)
    M = p.CalcMassMatrix(c)
    sc.controller.reflected_inertia = False
    p0 = make_control_plant(sc)
    c0 = p0.CreateDefaultContext()
    p0.SetPositions(c0, HOME_Q)
    dM = np.diag(M - p0.CalcMassMatrix(c0))
    # J_rotor N^2 from urdf/drives.yaml: 1e-5 * 100^2 = 0.1 (joints 1-3), 3e-6 * 100^2 = 0.03 (4-6)
    np.testing.assert_allclose(dM, [0.1, 0.1, 0.1, 0.03, 0.03, 0.03], rtol=1e-9)


def test_gain_rule_is_critically_damped() -> None:
    sc = default_scenario()
    kp, ki, kd = gains(sc.controller)
    w = 2 * np.pi * sc.controller.bandwidth_hz
    np.testing.assert_allclose(kp, w**2)
    np.testing.assert_allclose(kd, 2 * w)  # zeta = 1
    # characteristic polynomial s^2 + kd s + kp has a double real root at -w
    roots = np.roots([1.0, kd[0], kp[0]])
    np.testing.assert_allclose(roots.real, [-w, -w], rtol=1e-6)


def test_inverse_dynamics_holds_the_arm_and_gripper_force_is_limited() -> None:
    """Closed loop, real simulation: the arm holds HOME_Q under gravity; closing the empty
    gripper drives the fingers to the centre and the reported force never exceeds the limit."""
    from pydrake.systems.analysis import Simulator

    sc = default_scenario()
    arm = make_controlled_arm(sc)
    d = arm.diagram
    sim = Simulator(d)
    ctx = sim.get_mutable_context()
    plant = station_plant(arm.station)
    pc = plant.GetMyMutableContextFromRoot(ctx)
    inst = plant.GetModelInstanceByName("kejia_arm")
    q = plant.GetPositions(pc, inst)
    q[:6] = HOME_Q + 0.02  # start 20 mrad off: the controller must pull it in
    q[6:] = 0.03
    plant.SetPositions(pc, inst, q)
    d.GetInputPort(ports.GRIPPER_POSITION_COMMANDED).FixValue(ctx, [0.0])
    d.GetInputPort(ports.GRIPPER_FORCE_LIMIT).FixValue(ctx, [5.0])
    arm.hold(ctx, HOME_Q)
    sim.Initialize()
    forces = []
    for t in np.arange(0.05, 1.0001, 0.05):
        sim.AdvanceTo(t)
        forces.append(d.GetOutputPort(ports.GRIPPER_FORCE_MEASURED).Eval(ctx)[0])
    q_meas = d.GetOutputPort(ports.ARM_POSITION_MEASURED).Eval(ctx)
    np.testing.assert_allclose(q_meas, HOME_Q, atol=1e-4)  # 8 Hz critically damped: e(1 s) ~ 1e-20
    assert max(abs(f) for f in forces) <= 5.0 + 1e-9
    assert d.GetOutputPort(ports.GRIPPER_POSITION_MEASURED).Eval(ctx)[0] < 0.005
    np.testing.assert_array_equal(d.GetOutputPort(ports.ARM_STATUS).Eval(ctx), [ports.STATE_OPERATING, 0])


def test_simulated_arm_starts_where_the_player_holds_it() -> None:
    """q0 is the plant's default pose: a fresh context measures q0 and the player's desired state is
    q0 with zero velocity, so the first control step asks for no jump; a bad q0 is refused."""
    from kejia_arm.errors import InputError
    from kejia_arm.planning.world.scene import READY_Q

    arm = make_controlled_arm(default_scenario(), q0=READY_Q)
    ctx = arm.diagram.CreateDefaultContext()
    np.testing.assert_allclose(arm.diagram.GetOutputPort(ports.ARM_POSITION_MEASURED).Eval(ctx), READY_Q, atol=1e-12)
    desired = arm.diagram.GetOutputPort("desired_state").Eval(ctx)
    np.testing.assert_allclose(desired, np.r_[READY_Q, np.zeros(6)], atol=1e-12)
    for bad in ([0.0] * 5, [float("nan")] * 6):
        with pytest.raises(InputError, match="q0 needs 6 finite"):
            make_controlled_arm(default_scenario(), q0=bad)


def test_can_driver_station_exports_the_same_ports() -> None:
    """driver: can goes to kejia_arm.control.can_station.make_can_station (built, not run)."""
    sc = load_scenario(text="driver: can")
    try:
        import kejia_arm.control.can_station  # noqa: F401
    except ImportError:
        with pytest.raises(ScenarioError, match="driver"):
            make_station(sc)
        return
    st = make_station(sc)
    check_station_ports(st)
    assert station_plant(st) is None or st.GetSubsystemByName("plant") is not None


def test_joint_sensor_quantizes_and_applies_backlash_on_the_torque_side() -> None:
    from pydrake.systems.analysis import Simulator

    from kejia_arm.control.joint_sensor import make_joint_sensor, quantize
    from kejia_arm.system.model.drive_parameters import load_drive_parameters

    counts = load_drive_parameters().encoder_counts
    res = 2 * np.pi / counts
    rng = np.random.default_rng(5)
    th = rng.uniform(-3, 3, (1000, 6))
    qz = quantize(th, counts)
    assert np.all(np.abs(qz - th) <= res / 2 + 1e-15)
    np.testing.assert_allclose(qz / res, np.round(qz / res), atol=1e-6)  # integer counts

    b = np.full(6, 1e-3)
    sensor = make_joint_sensor(0.001, counts, b, 0.005)
    sim = Simulator(sensor)
    ctx = sim.get_mutable_context()
    q = rng.uniform(-1, 1, 6)
    sensor.GetInputPort("state").FixValue(ctx, np.r_[q, np.zeros(6)])
    tau = np.array([1.0, -1.0, 1.0, -1.0, 1.0, -1.0])
    port = sensor.GetInputPort("torque")
    port.FixValue(ctx, tau)
    sim.Initialize()
    sim.AdvanceTo(0.02)  # > traverse time: the motor sits on the pressed flank
    m = sensor.GetOutputPort("position").Eval(ctx)
    np.testing.assert_allclose(m, quantize(q + np.sign(tau) * b / 2, counts), atol=1e-12)
    port.FixValue(ctx, -tau)
    sim.AdvanceTo(0.0225)  # half-way across the gap (2.5 ms of 5 ms)
    m_mid = sensor.GetOutputPort("position").Eval(ctx)
    assert np.all(np.abs(m_mid - q) < b / 2 * 0.5)  # crossing: neither flank
    sim.AdvanceTo(0.04)
    np.testing.assert_allclose(
        sensor.GetOutputPort("position").Eval(ctx), quantize(q - np.sign(tau) * b / 2, counts), atol=1e-12
    )
    np.testing.assert_allclose(sensor.GetOutputPort("velocity").Eval(ctx), 0.0, atol=1e-9)


@pytest.mark.parametrize("fraction", [0.0, 0.5])
def test_the_loops_fixed_step_integrator_tracks_as_drakes_error_controlled_one(fraction: float) -> None:
    """``ControlledArm.simulator()`` integrates the PID integral (the loop's one continuous state) by fixed-step
    explicit Euler at the control period instead of Drake's error-controlled RK3. On a 1 s move of every joint with the
    integral on (``integral_fraction`` 0.5: ki = 0.5 w^3) and off, the measured joint angles of the two agree
    within 1e-6 rad at every logged sample, and the integral state within 1e-6 rad s (independent: the
    default Simulator with its default accuracy)."""
    from pydrake.systems.analysis import Simulator
    from pydrake.trajectories import PiecewisePolynomial

    from kejia_arm.control.scenario import apply_overrides

    sc = apply_overrides(default_scenario(), [f"controller.integral_fraction={fraction}"])
    q1 = HOME_Q + np.array([0.3, -0.2, -0.1, 0.3, -0.3, 0.2])
    traj = PiecewisePolynomial.CubicWithContinuousSecondDerivatives(
        [0.0, 0.5, 1.0], np.column_stack([HOME_Q, 0.5 * (HOME_Q + q1), q1]), np.zeros(6), np.zeros(6)
    )
    runs = []
    for fixed in (True, False):
        arm = make_controlled_arm(sc)
        sim = arm.simulator() if fixed else Simulator(arm.diagram)
        ctx = sim.get_mutable_context()
        arm.diagram.GetInputPort(ports.GRIPPER_POSITION_COMMANDED).FixValue(ctx, [0.03])
        arm.diagram.GetInputPort(ports.GRIPPER_FORCE_LIMIT).FixValue(ctx, [5.0])
        sim.Initialize()
        arm.play(ctx, traj, 0.0)
        sim.AdvanceTo(1.3)
        mq = arm.loggers["measured_q"].FindLog(ctx)
        runs.append((mq.data().copy(), ctx.get_continuous_state_vector().CopyToVector()))
    (q_fixed, z_fixed), (q_ref, z_ref) = runs
    assert q_fixed.shape == q_ref.shape and q_fixed.shape[1] > 100
    assert np.max(np.abs(q_fixed - q_ref)) < 1e-6
    np.testing.assert_allclose(z_fixed, z_ref, atol=1e-6)
    assert np.max(np.abs(q_fixed[:, -1] - q1)) < 5e-3  # and the move was made


def test_a_simulated_station_does_not_load_the_can_stack():
    """The simulated pick's scenario, validation and station need neither python-can nor canopen (their
    import alone is ~0.1-0.2 s of every pick); a CAN scenario still loads python-can to check its adapter."""
    import subprocess
    import sys

    code = (
        "import sys\n"
        "from kejia_arm.control.scenario import default_scenario, load_scenario\n"
        "from kejia_arm.control.station import make_station\n"
        "make_station(default_scenario())\n"
        "print(sorted(m for m in ('can', 'canopen') if m in sys.modules))\n"
        "load_scenario(text='driver: can\\ncan:\\n  interface: virtual\\n')\n"
        "print('can' in sys.modules)\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split("\n")[:2] == ["[]", "True"], r.stdout
