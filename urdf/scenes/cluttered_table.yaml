# The table of table_pick with clutter: tall and low boxes, a bottle, a book stack and a
# ball that are not to be touched, around two graspable objects.
name: cluttered_table
description: Table with five obstacles and two graspable objects between them.
robot:
  X_WB: {xyz: [0.0, 0.0, 1.0], rpy_deg: [0, 0, 0]}
  q_start_deg: [0, 60, -150, 180, 110, 0]   # "ready": the folded home (Table 3.1) self-collides
tables:
  - {name: table, top_center: [0.30, 0.0, 0.32], size: [0.50, 0.80], thickness: 0.03}
obstacles:
  - {name: tall_box, kind: box, size: [0.06, 0.06, 0.18], X_W: {xyz: [0.31, 0.10, 0.41], rpy_deg: [0, 0, 20]}}
  - {name: bottle, kind: cylinder, radius: 0.03, length: 0.16, X_W: {xyz: [0.29, -0.13, 0.40]}}
  - {name: low_box, kind: box, size: [0.10, 0.08, 0.04], X_W: {xyz: [0.14, -0.24, 0.34], rpy_deg: [0, 0, -15]}}
  - {name: book_stack, kind: box, size: [0.14, 0.10, 0.06], X_W: {xyz: [0.38, -0.02, 0.35]}}
  - {name: ball, kind: sphere, radius: 0.035, X_W: {xyz: [0.12, 0.24, 0.355]}}
objects:
  - name: red_box
    kind: box
    size: [0.04, 0.04, 0.08]
    mass: 0.10
    X_W: {xyz: [0.20, 0.0, 0.36], rpy_deg: [0, 0, 0]}
    place: {xyz: [0.14, -0.06, 0.36], rpy_deg: [0, 0, 0]}
    color: [0.85, 0.15, 0.15, 1.0]
  - name: blue_can
    kind: cylinder
    radius: 0.025
    length: 0.10
    mass: 0.15
    X_W: {xyz: [0.17, 0.13, 0.37], rpy_deg: [0, 0, 0]}
    place: {xyz: [0.16, 0.06, 0.37], rpy_deg: [0, 0, 0]}
    color: [0.15, 0.30, 0.85, 1.0]
placement_regions:
  - {name: gap, center: [0.19, 0.0, 0.32], size: [0.06, 0.14], yaw_deg: [-30, 30]}
default_object: red_box
