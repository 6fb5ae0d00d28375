"""Gripper position control with a force limit (the simulated station's finger drives).

Each finger is a prismatic joint along ±y of the tool frame (0 = closed at the centre,
0.04 m = fully open). The gripper is commanded by one opening ``w_cmd`` (each finger's
distance from the centre, m) and a force limit ``F_max`` (N per finger). Per finger::

    f = clip(kp·(w_ref − w) − kd·ẇ, −F_max, F_max)

where ``w_ref`` follows ``w_cmd`` at the finger speed limit (``urdf/drives.yaml``
gripper.velocity): at each control tick ``w_ref += clip(clip(w_cmd, 0, 0.04) − w_ref, ±speed·period)``,
a discrete affine system with saturations. The law itself is Drake primitives too (gains and
saturations; the clip at the force limit written with two ramps), so no Python runs at a plant step. When the
fingers close on an object narrower than the command, the position error is large and each
finger presses with ``F_max``: the grip force is set by the force limit, as in a
current-limited servo gripper.

The law acts on the *mean* opening ``w = (w_left + w_right)/2``; the fingers of a parallel
gripper are coupled mechanically (one screw or rack drives both), which the model imitates
with a stiff spring-damper on their difference, ``±(−k_sym·(w_left − w_right)/2 −
d_sym·(ẇ_left − ẇ_right)/2)``, outside the force limit. Without it two force-saturated
fingers hold an object in neutral equilibrium anywhere between them, and lateral inertia
during transport slides it sideways in the hand.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import AffineSystem, MatrixGain, Multiplexer, Saturation

from kejia_arm.errors import InputError

#: stiffness (N/m) and damping (N s/m) of the finger coupling
K_SYM = 5000.0
D_SYM = 22.0


def _add_force_law(b: DiagramBuilder, ref: AffineSystem, kp: float, kd: float, cap: float) -> None:
    """The force law of the module docstring in primitives, its inputs ``finger_state`` and ``force_limit`` and
    outputs exported. With s = (x (4), w_ref, F) and F the force limit clipped to [0, cap]: u = kp (w_ref - w) -
    kd w' is linear in s, and clip(u, -F, F) = u - relu(u - F) + relu(-u - F) for F >= 0 (relu a saturation
    at [0, inf)), so every output is a matrix times (s, relu(u - F), relu(-u - F))."""
    limit = b.AddNamedSystem("force_limit_range", Saturation([0.0], [cap]))
    s = b.AddNamedSystem("law_inputs", Multiplexer([4, 1, 1]))
    u = np.array([-kp / 2, -kp / 2, -kd / 2, -kd / 2, kp, 0.0])
    F = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 1.0])
    excess = b.AddNamedSystem("force_excess", MatrixGain(np.vstack([u - F, -u - F])))
    relu = b.AddNamedSystem("force_excess_positive", Saturation([0.0, 0.0], [np.inf, np.inf]))
    all_in = b.AddNamedSystem("law_terms", Multiplexer([6, 2]))
    f = np.r_[u, -1.0, 1.0]  # the clipped force on (s, relu(u - F), relu(-u - F))
    f_sym = np.r_[-K_SYM / 2, K_SYM / 2, -D_SYM / 2, D_SYM / 2, 0.0, 0.0, 0.0, 0.0]
    outputs = {
        "finger_force": np.vstack([f + f_sym, f - f_sym]),
        "opening": np.array([[0.5, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]]),
        "grip_force": -f[None, :],  # the mean of the finger forces: the coupling cancels
    }
    b.Connect(ref.get_output_port(), s.get_input_port(1))
    b.Connect(limit.get_output_port(), s.get_input_port(2))
    b.Connect(s.get_output_port(), excess.get_input_port())
    b.Connect(excess.get_output_port(), relu.get_input_port())
    b.Connect(s.get_output_port(), all_in.get_input_port(0))
    b.Connect(relu.get_output_port(), all_in.get_input_port(1))
    for name, M in outputs.items():
        gain = b.AddNamedSystem(name, MatrixGain(M))
        b.Connect(all_in.get_output_port(), gain.get_input_port())
        b.ExportOutput(gain.get_output_port(), name)
    b.ExportInput(s.get_input_port(0), "finger_state")
    b.ExportInput(limit.get_input_port(), "force_limit")


def make_gripper_controller(
    kp: float, kd: float, force_limit_max: float, speed: float, period: float, w0: float
) -> Diagram:
    """The gripper controller, a Diagram. Inputs: ``finger_state`` (4: w_left, w_right, ẇ_left, ẇ_right),
    ``position_commanded`` (1, m), ``force_limit`` (1, N). Outputs: ``finger_force`` (2, N), ``opening``
    (1, m: the mean finger opening), ``grip_force`` (1, N: the mean squeezing force of the fingers, positive
    when closing), by the module's law from the reference ``w_ref``, which starts at ``w0`` (m) and moves
    towards the command by at most ``speed`` (m/s) · ``period`` (s) a tick. ``kp`` N/m, ``kd`` N s/m,
    ``force_limit_max`` N (the hard cap on the force limit, whatever the input asks)."""
    if not (kp > 0 and kd >= 0 and force_limit_max > 0 and speed > 0 and period > 0):
        raise InputError("gripper controller: kp, force limit, speed and period must be positive, kd >= 0")
    step = float(speed) * float(period)
    b = DiagramBuilder()
    command = b.AddNamedSystem("command_range", Saturation([0.0], [0.04]))
    pair = b.AddNamedSystem("command_and_reference", Multiplexer([1, 1]))
    error = b.AddNamedSystem("reference_error", MatrixGain(np.array([[1.0, -1.0]])))
    slew = b.AddNamedSystem("reference_slew", Saturation([-step], [step]))
    # w_ref(k+1) = w_ref(k) + the limited error, output w_ref(k): A = B = C = 1, D = 0
    one, zero = np.ones((1, 1)), np.zeros((1, 1))
    ref = b.AddNamedSystem(
        "reference", AffineSystem(one, one, np.zeros(1), one, zero, np.zeros(1), float(period))
    )
    ref.configure_default_state(np.array([float(w0)]))
    b.Connect(command.get_output_port(), pair.get_input_port(0))
    b.Connect(ref.get_output_port(), pair.get_input_port(1))
    b.Connect(pair.get_output_port(), error.get_input_port())
    b.Connect(error.get_output_port(), slew.get_input_port())
    b.Connect(slew.get_output_port(), ref.get_input_port())
    _add_force_law(b, ref, float(kp), float(kd), float(force_limit_max))
    b.ExportInput(command.get_input_port(), "position_commanded")
    diagram = b.Build()
    diagram.set_name("gripper_controller")
    return diagram
