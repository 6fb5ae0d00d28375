"""The settings of the clear-the-table task (scenario block ``task.clear``; :mod:`kejia_arm.control.clear_table`)."""

# no "from __future__ import annotations": Drake's yaml_load_typed reads the field types at run time
from collections.abc import Callable
from dataclasses import dataclass, field

from kejia_arm.system import input_files

#: the stages of the clear-the-table task per object, in order (control/clear_table.py)
CLEAR_STAGES = (
    "look_again",
    "plan",
    "approach",
    "grasp",
    "lift",
    "verify_grasp",
    "transport",
    "place",
    "retreat",
    "check_placed",
)


@dataclass
class ClearTableSettings:
    """The clear-the-table task (``kejia-arm task``, :mod:`kejia_arm.control.clear_table`).

    ``objects``: 0 = the scene's own objects; 1..6 = that many objects generated on the scene's supports with
    the scenario's seed (:func:`kejia_arm.planning.grasping.task_scenes.generate_scene`). ``place``: ``bin``
    (into the scene's bin), ``target`` (each at its place target) or "" (the bin where the scene has one).
    ``lift_height`` (m): the task's lift, tried before ``task.lift_height``: the carried object passes over the
    others, up to 0.10 m tall, on its way (with 0.06 m a carried can knocked a box over). ``attempts``: grasps
    tried per object (a missed grasp, a dropped object count one each). ``lying``: the
    first generated object is a box lying on its side (on by default; docs/task.md).
    ``grasp_opening_tolerance`` (m): a finger that closed
    further than this past the grasp's expected travel closed on nothing. ``stages``: the stages run for each
    object, a list of the names of :data:`CLEAR_STAGES` in that order (a stage left out is not run).
    """

    objects: int = 0
    place: str = ""
    lift_height: float = 0.09
    attempts: int = 3
    lying: bool = True
    grasp_opening_tolerance: float = 0.006
    stages: list[str] = field(default_factory=lambda: list(CLEAR_STAGES))

    def check(self, bad: Callable[[str, str], None]) -> None:
        """Call ``bad(field, what)`` for the first bad value (the numbers' ranges are the scenario's
        ``PLAUSIBLE_RANGES``)."""
        if self.place not in ("", "bin", "target"):
            bad("task.clear.place", f"must be bin, target or empty, got {input_files.describe(self.place)}")
        for k, st in enumerate(self.stages):
            if st not in CLEAR_STAGES:
                bad(
                    f"task.clear.stages[{k}]",
                    f"unknown stage {input_files.describe(st)} (stages: {', '.join(CLEAR_STAGES)})",
                )
        order = [CLEAR_STAGES.index(st) for st in self.stages]
        if order != sorted(set(order)):
            bad("task.clear.stages", f"must name each stage once, in the order {', '.join(CLEAR_STAGES)}")
        if "plan" not in self.stages:
            bad("task.clear.stages", "needs the plan stage (the other stages play its plan)")
