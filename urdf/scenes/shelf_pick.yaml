# A wall-mounted shelf compartment open toward the arm (-x): objects stand on its bottom
# board at z_W = 0.32 (z_B = -0.68), where tilted-down grasps are reachable; the side walls
# and the top board (z_B = -0.24) fence the approach in.
name: shelf_pick
description: A shelf compartment with side walls, back wall and top board; a box and a cylinder inside.
robot:
  X_WB: {xyz: [0.0, 0.0, 1.0], rpy_deg: [0, 0, 0]}
  q_start_deg: [0, 60, -150, 180, 110, 0]   # "ready": the folded home (Table 3.1) self-collides
shelves:
  - {name: shelf, X_W: {xyz: [0.12, 0.0, 0.32]}, inner_size: [0.26, 0.44, 0.42], thickness: 0.02}
objects:
  - name: green_box
    kind: box
    size: [0.04, 0.05, 0.08]
    mass: 0.10
    X_W: {xyz: [0.21, 0.0, 0.36], rpy_deg: [0, 0, 0]}
    place: {xyz: [0.16, -0.06, 0.36], rpy_deg: [0, 0, 0]}
    color: [0.15, 0.70, 0.20, 1.0]
  - name: yellow_can
    kind: cylinder
    radius: 0.025
    length: 0.10
    mass: 0.15
    X_W: {xyz: [0.19, 0.12, 0.37], rpy_deg: [0, 0, 0]}
    place: {xyz: [0.14, 0.10, 0.37], rpy_deg: [0, 0, 0]}
    color: [0.90, 0.80, 0.10, 1.0]
placement_regions:
  - {name: board, center: [0.21, 0.0, 0.32], size: [0.08, 0.24], yaw_deg: [-30, 30]}
default_object: green_box
