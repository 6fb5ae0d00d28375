# The table of table_pick with an open bin on it, to the arm's right: the clear-the-table task
# (kejia-arm task) puts every object into the bin. The bin is five obstacles, a floor plate and four
# walls named bin_* (planning/grasping/task_scenes.py reads them); its inner area, 0.15 x 0.24 m, lies
# 0.09-0.35 m from axis 1 at z_B = -0.67 (targets are drawn where the set-downs reach, 0.12-0.28 m). Walls 0.035 m above the floor: the
# task lifts 0.09 m and each set-down starts above its target, so the carried object clears them.
name: table_bin
description: One table with an open bin to the arm's right; the objects are put into the bin.
robot:
  X_WB: {xyz: [0.0, 0.0, 1.0], rpy_deg: [0, 0, 0]}
  q_start_deg: [0, 60, -150, 180, 110, 0]   # "ready": the folded home (Table 3.1) self-collides
tables:
  - {name: table, top_center: [0.30, 0.0, 0.32], size: [0.50, 0.80], thickness: 0.03}
obstacles:
  - {name: bin_floor, kind: box, size: [0.22, 0.28, 0.006], X_W: {xyz: [0.17, -0.16, 0.323]}, color: [0.5, 0.5, 0.52, 1.0]}
  - {name: bin_wall_near, kind: box, size: [0.01, 0.30, 0.041], X_W: {xyz: [0.055, -0.16, 0.3405]}, color: [0.5, 0.5, 0.52, 1.0]}
  - {name: bin_wall_far, kind: box, size: [0.01, 0.30, 0.041], X_W: {xyz: [0.285, -0.16, 0.3405]}, color: [0.5, 0.5, 0.52, 1.0]}
  - {name: bin_wall_left, kind: box, size: [0.22, 0.01, 0.041], X_W: {xyz: [0.17, -0.015, 0.3405]}, color: [0.5, 0.5, 0.52, 1.0]}
  - {name: bin_wall_right, kind: box, size: [0.22, 0.01, 0.041], X_W: {xyz: [0.17, -0.305, 0.3405]}, color: [0.5, 0.5, 0.52, 1.0]}
objects:
  - name: red_box
    kind: box
    size: [0.04, 0.04, 0.08]
    mass: 0.10
    X_W: {xyz: [0.20, 0.06, 0.36], rpy_deg: [0, 0, 10]}
    place: {xyz: [0.15, -0.09, 0.366], rpy_deg: [0, 0, 0]}
    color: [0.85, 0.15, 0.15, 1.0]
  - name: blue_can
    kind: cylinder
    radius: 0.025
    length: 0.10
    mass: 0.15
    X_W: {xyz: [0.16, 0.15, 0.37], rpy_deg: [0, 0, 0]}
    place: {xyz: [0.17, -0.16, 0.376], rpy_deg: [0, 0, 0]}
    color: [0.15, 0.30, 0.85, 1.0]
placement_regions:
  - {name: front, center: [0.19, 0.10, 0.32], size: [0.12, 0.16], yaw_deg: [-45, 45]}
default_object: red_box
