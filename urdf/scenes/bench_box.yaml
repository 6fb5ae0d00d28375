# Planning benchmark suite 'box' (generated; do not edit by hand).
# Regenerate: python -m kejia_arm.planning.benchmark_suites --write --suite box --problems 8 --seed 20261214
# Each problem's 'scene' is a scene mapping (planning/scene.py); angles in rad.
benchmark_suite: box
format: 1
generator: {seed: 20261214, problems: 8, prescreen_timeout: 3.0, max_goals: 6, format: 1}
feasibility_counts: {feasible: 6, infeasible: 2, unknown: 0}
problems:
- id: box_000
  index: 0
  seed: [20261214, 2, 0]
  target: target
  feasibility: feasible
  reason: 'pre-screen: RRTConnect: exact solution'
  q_start: [0.154485012, 1.019715426, -2.78964134, 3.16338804, 1.739496447, 0.145214131]
  finger_open: 0.0344
  goals:
  - [-0.236994856, 0.015964403, -2.667216578, 2.608012091, 1.680968958, -0.280229782]
  grasps:
  - [-0.362430691, 0.042364004, -2.823639247, 2.705843766, 1.771774163, -0.172695748]
  witness:
  - [0.154485012, 1.019715426, -2.78964134, 3.16338804, 1.739496447, 0.145214131]
  - [0.196853333, 0.645742257, -2.121462723, 3.029075006, 1.766641085, -0.366046568]
  - [-0.236994856, 0.015964403, -2.667216578, 2.608012091, 1.680968958, -0.280229782]
  stats: {grasp_poses: 144, poses_with_ik: 7, ik_candidates: 7, pre_free: 1, grasp_free: 1, goals: 1, prescreen_s: 0.048, direct: false}
  scene:
    name: box_000
    description: 'box: the target inside an open-top box on a table'
    robot:
      X_WB:
        xyz: [0.0, 0.0, 1.0]
        rpy_deg: [0, 0, 0]
    tables:
    - name: table
      top_center: [0.25519, -0.15772, 0.3444]
      size: [0.5, 0.8]
      thickness: 0.03
    obstacles:
    - name: box_floor
      kind: box
      size: [0.16601925820380414, 0.16601925820380414, 0.01]
      X_W:
        xyz: [0.21746, -0.1344, 0.3494]
        rpy_deg: [0.0, 0.0, -44.173]
    - name: box_wall0
      kind: box
      size: [0.01, 0.16601925820380414, 0.0313]
      X_W:
        xyz: [0.27342, -0.18876, 0.37003]
        rpy_deg: [0.0, 0.0, -44.173]
    - name: box_wall1
      kind: box
      size: [0.01, 0.16601925820380414, 0.0313]
      X_W:
        xyz: [0.16151, -0.08004, 0.37003]
        rpy_deg: [0.0, 0.0, -44.173]
    - name: box_wall2
      kind: box
      size: [0.14601925820380415, 0.01, 0.0313]
      X_W:
        xyz: [0.27182, -0.07845, 0.37003]
        rpy_deg: [0.0, 0.0, -44.173]
    - name: box_wall3
      kind: box
      size: [0.14601925820380415, 0.01, 0.0313]
      X_W:
        xyz: [0.1631, -0.19035, 0.37003]
        rpy_deg: [0.0, 0.0, -44.173]
    objects:
    - name: target
      kind: box
      size: [0.0488, 0.0514, 0.0847]
      mass: 0.1
      X_W: &id001
        xyz: [0.21746, -0.1344, 0.39675]
        rpy_deg: [0.0, 0.0, 40.707]
      place: *id001
      color: [0.85, 0.15, 0.15, 1.0]
    default_object: target
- id: box_001
  index: 1
  seed: [20261214, 2, 1]
  target: target
  feasibility: infeasible
  reason: no grasp pose of the target has an in-limit IK solution
  q_start: [0.060346501, 0.853560572, -2.729998438, 3.33693449, 1.98895145, 0.215859665]
  finger_open: 0.04
  goals: []
  grasps: []
  witness: null
  stats: {grasp_poses: 148, poses_with_ik: 9, ik_candidates: 0}
  scene:
    name: box_001
    description: 'box: the target inside an open-top box on a table'
    robot:
      X_WB:
        xyz: [0.0, 0.0, 1.0]
        rpy_deg: [0, 0, 0]
    tables:
    - name: table
      top_center: [0.2399, -0.18014, 0.3393]
      size: [0.5, 0.8]
      thickness: 0.03
    obstacles:
    - name: box_floor
      kind: box
      size: [0.1526908368991648, 0.1526908368991648, 0.01]
      X_W:
        xyz: [0.15311, -0.11497, 0.3443]
        rpy_deg: [0.0, 0.0, -30.733]
    - name: box_wall0
      kind: box
      size: [0.01, 0.1526908368991648, 0.0333]
      X_W:
        xyz: [0.21444, -0.15143, 0.36593]
        rpy_deg: [0.0, 0.0, -30.733]
    - name: box_wall1
      kind: box
      size: [0.01, 0.1526908368991648, 0.0333]
      X_W:
        xyz: [0.09178, -0.07851, 0.36593]
        rpy_deg: [0.0, 0.0, -30.733]
    - name: box_wall2
      kind: box
      size: [0.1326908368991648, 0.01, 0.0333]
      X_W:
        xyz: [0.18957, -0.05365, 0.36593]
        rpy_deg: [0.0, 0.0, -30.733]
    - name: box_wall3
      kind: box
      size: [0.1326908368991648, 0.01, 0.0333]
      X_W:
        xyz: [0.11665, -0.1763, 0.36593]
        rpy_deg: [0.0, 0.0, -30.733]
    objects:
    - name: target
      kind: box
      size: [0.0353, 0.0485, 0.0846]
      mass: 0.1
      X_W: &id002
        xyz: [0.15311, -0.11497, 0.3916]
        rpy_deg: [0.0, 0.0, 75.68]
      place: *id002
      color: [0.85, 0.15, 0.15, 1.0]
    default_object: target
- id: box_002
  index: 2
  seed: [20261214, 2, 2]
  target: target
  feasibility: feasible
  reason: 'pre-screen: RRTConnect: exact solution'
  q_start: [0.04527774, 0.993626479, -2.773327969, 3.010622554, 1.838760448, -0.067285992]
  finger_open: 0.0285
  goals:
  - [-0.733417006, 0.051568359, -2.701844959, 4.541609271, 1.77677611, 0.50216469]
  - [0.853832496, 0.018567679, -2.744108237, 1.616616433, 1.837376807, -0.431209959]
  grasps:
  - [-0.452514938, 0.07689922, -2.76254799, 4.301857403, 1.664335059, 0.431205143]
  - [0.596171778, 0.055325145, -2.792603483, 1.846955011, 1.73805144, -0.402624545]
  witness:
  - [0.04527774, 0.993626479, -2.773327969, 3.010622554, 1.838760448, -0.067285992]
  - [-0.340461018, 1.191972658, -2.585551952, 3.189630596, 1.806337983, -0.177657845]
  - [-1.05789295, 0.282895276, -2.164482693, 3.88921195, 1.467768755, 0.176546686]
  - [-0.733417006, 0.051568359, -2.701844959, 4.541609271, 1.77677611, 0.50216469]
  stats: {grasp_poses: 384, poses_with_ik: 29, ik_candidates: 7, pre_free: 4, grasp_free: 2, goals: 2, prescreen_s: 0.155, direct: false}
  scene:
    name: box_002
    description: 'box: the target inside an open-top box on a table'
    robot:
      X_WB:
        xyz: [0.0, 0.0, 1.0]
        rpy_deg: [0, 0, 0]
    tables:
    - name: table
      top_center: [0.29945, 0.0182, 0.36131]
      size: [0.5, 0.8]
      thickness: 0.03
    obstacles:
    - name: box_floor
      kind: box
      size: [0.17399837260643844, 0.17399837260643844, 0.01]
      X_W:
        xyz: [0.19807, 0.01204, 0.36631]
        rpy_deg: [0.0, 0.0, -9.983]
    - name: box_wall0
      kind: box
      size: [0.01, 0.17399837260643844, 0.0459]
      X_W:
        xyz: [0.27882, -0.00218, 0.39427]
        rpy_deg: [0.0, 0.0, -9.983]
    - name: box_wall1
      kind: box
      size: [0.01, 0.17399837260643844, 0.0459]
      X_W:
        xyz: [0.11731, 0.02625, 0.39427]
        rpy_deg: [0.0, 0.0, -9.983]
    - name: box_wall2
      kind: box
      size: [0.15399837260643845, 0.01, 0.0459]
      X_W:
        xyz: [0.21228, 0.09279, 0.39427]
        rpy_deg: [0.0, 0.0, -9.983]
    - name: box_wall3
      kind: box
      size: [0.15399837260643845, 0.01, 0.0459]
      X_W:
        xyz: [0.18385, -0.06872, 0.39427]
        rpy_deg: [0.0, 0.0, -9.983]
    objects:
    - name: target
      kind: cylinder
      radius: 0.0185
      length: 0.1148
      mass: 0.1
      X_W: &id003
        xyz: [0.19807, 0.01204, 0.42871]
        rpy_deg: [0.0, 0.0, 18.117]
      place: *id003
      color: [0.85, 0.15, 0.15, 1.0]
    default_object: target
- id: box_003
  index: 3
  seed: [20261214, 2, 3]
  target: target
  feasibility: feasible
  reason: 'pre-screen: RRTConnect: exact solution'
  q_start: [-0.079284288, 0.909465629, -2.402269981, 3.077322026, 2.023975821, -0.185197421]
  finger_open: 0.0311
  goals:
  - [-0.965733229, 0.122995053, -2.687083143, 4.064234381, 1.487591938, 0.467405679]
  - [0.237743141, 0.062818954, -2.748216399, 1.939943664, 1.683396255, -0.43935147]
  - [0.248416442, 0.069258437, -2.915352005, 1.583599279, 1.566899088, -0.295474137]
  - [-1.083446804, 0.050473455, -2.764700406, 4.400182861, 1.717325412, 0.420648731]
  - [0.270584412, 0.004596776, -2.848156752, 1.640966653, 1.823374313, -0.308102009]
  - [-0.925943272, 0.035809597, -2.607152194, 4.029108734, 1.475082921, 0.448283771]
  grasps:
  - [-0.732224184, 0.106592972, -2.787015921, 3.846881863, 1.482801454, 0.303274168]
  - [-0.004115355, 0.076195393, -2.830143858, 2.151964976, 1.626576645, -0.333225785]
  - [0.026340146, 0.063498174, -2.930014574, 1.797709655, 1.507387653, -0.267848698]
  - [-0.844668118, 0.069302958, -2.8418619, 4.190381155, 1.656262833, 0.32964198]
  - [0.054786451, 0.041186856, -2.90167141, 1.841702833, 1.765608893, -0.280391577]
  - [-0.705972736, 0.01796437, -2.710865786, 3.821832532, 1.485035881, 0.286365707]
  witness:
  - [-0.079284288, 0.909465629, -2.402269981, 3.077322026, 2.023975821, -0.185197421]
  - [-1.0603195, 0.20480399, -2.523342573, 4.335402718, 1.718362032, 0.15207232]
  - [-0.965733229, 0.122995053, -2.687083143, 4.064234381, 1.487591938, 0.467405679]
  stats: {grasp_poses: 384, poses_with_ik: 34, ik_candidates: 25, pre_free: 9, grasp_free: 6, goals: 6, prescreen_s: 0.088, direct: false}
  scene:
    name: box_003
    description: 'box: the target inside an open-top box on a table'
    robot:
      X_WB:
        xyz: [0.0, 0.0, 1.0]
        rpy_deg: [0, 0, 0]
    tables:
    - name: table
      top_center: [0.27433, -0.12143, 0.35486]
      size: [0.5, 0.8]
      thickness: 0.03
    obstacles:
    - name: box_floor
      kind: box
      size: [0.16047964177923055, 0.16047964177923055, 0.01]
      X_W:
        xyz: [0.20741, -0.09181, 0.35986]
        rpy_deg: [0.0, 0.0, -26.895]
    - name: box_wall0
      kind: box
      size: [0.01, 0.16047964177923055, 0.0373]
      X_W:
        xyz: [0.27451, -0.12584, 0.38353]
        rpy_deg: [0.0, 0.0, -26.895]
    - name: box_wall1
      kind: box
      size: [0.01, 0.16047964177923055, 0.0373]
      X_W:
        xyz: [0.1403, -0.05777, 0.38353]
        rpy_deg: [0.0, 0.0, -26.895]
    - name: box_wall2
      kind: box
      size: [0.14047964177923056, 0.01, 0.0373]
      X_W:
        xyz: [0.24144, -0.02471, 0.38353]
        rpy_deg: [0.0, 0.0, -26.895]
    - name: box_wall3
      kind: box
      size: [0.14047964177923056, 0.01, 0.0373]
      X_W:
        xyz: [0.17337, -0.15891, 0.38353]
        rpy_deg: [0.0, 0.0, -26.895]
    objects:
    - name: target
      kind: cylinder
      radius: 0.0211
      length: 0.1129
      mass: 0.1
      X_W: &id004
        xyz: [0.20741, -0.09181, 0.42131]
        rpy_deg: [0.0, 0.0, 7.16]
      place: *id004
      color: [0.85, 0.15, 0.15, 1.0]
    default_object: target
- id: box_004
  index: 4
  seed: [20261214, 2, 4]
  target: target
  feasibility: infeasible
  reason: every pre-grasp configuration collides (or leaves the limits)
  q_start: [0.092455342, 1.273659865, -2.398682235, 3.362014998, 1.918901695, -0.126703929]
  finger_open: 0.03095
  goals: []
  grasps: []
  witness: null
  stats: {grasp_poses: 132, poses_with_ik: 10, ik_candidates: 1, pre_free: 0}
  scene:
    name: box_004
    description: 'box: the target inside an open-top box on a table'
    robot:
      X_WB:
        xyz: [0.0, 0.0, 1.0]
        rpy_deg: [0, 0, 0]
    tables:
    - name: table
      top_center: [0.24559, 0.17229, 0.35545]
      size: [0.5, 0.8]
      thickness: 0.03
    obstacles:
    - name: box_floor
      kind: box
      size: [0.1543563069872639, 0.1543563069872639, 0.01]
      X_W:
        xyz: [0.16218, 0.11377, 0.36045]
        rpy_deg: [0.0, 0.0, 47.689]
    - name: box_wall0
      kind: box
      size: [0.01, 0.1543563069872639, 0.0476]
      X_W:
        xyz: [0.21076, 0.16715, 0.38924]
        rpy_deg: [0.0, 0.0, 47.689]
    - name: box_wall1
      kind: box
      size: [0.01, 0.1543563069872639, 0.0476]
      X_W:
        xyz: [0.11359, 0.0604, 0.38924]
        rpy_deg: [0.0, 0.0, 47.689]
    - name: box_wall2
      kind: box
      size: [0.13435630698726392, 0.01, 0.0476]
      X_W:
        xyz: [0.1088, 0.16236, 0.38924]
        rpy_deg: [0.0, 0.0, 47.689]
    - name: box_wall3
      kind: box
      size: [0.13435630698726392, 0.01, 0.0476]
      X_W:
        xyz: [0.21555, 0.06518, 0.38924]
        rpy_deg: [0.0, 0.0, 47.689]
    objects:
    - name: target
      kind: box
      size: [0.0451, 0.0419, 0.1029]
      mass: 0.1
      X_W: &id005
        xyz: [0.16218, 0.11377, 0.4169]
        rpy_deg: [0.0, 0.0, -0.683]
      place: *id005
      color: [0.85, 0.15, 0.15, 1.0]
    default_object: target
- id: box_005
  index: 5
  seed: [20261214, 2, 5]
  target: target
  feasibility: feasible
  reason: 'pre-screen: RRTConnect: exact solution'
  q_start: [-0.13640264, 1.095630887, -2.501104964, 3.333816211, 1.937550396, 0.020361338]
  finger_open: 0.02995
  goals:
  - [-0.110062504, 0.028935461, -2.530251571, 3.258203703, 1.458780431, 0.080346966]
  grasps:
  - [-0.075786294, 0.022910207, -2.686583499, 3.227935081, 1.618453016, 0.045814196]
  witness:
  - [-0.13640264, 1.095630887, -2.501104964, 3.333816211, 1.937550396, 0.020361338]
  - [-0.229730758, 0.409825207, -2.319757902, 3.285275914, 1.709195138, 0.041270566]
  - [-0.110062504, 0.028935461, -2.530251571, 3.258203703, 1.458780431, 0.080346966]
  stats: {grasp_poses: 152, poses_with_ik: 8, ik_candidates: 5, pre_free: 1, grasp_free: 1, goals: 1, prescreen_s: 0.1, direct: false}
  scene:
    name: box_005
    description: 'box: the target inside an open-top box on a table'
    robot:
      X_WB:
        xyz: [0.0, 0.0, 1.0]
        rpy_deg: [0, 0, 0]
    tables:
    - name: table
      top_center: [0.29982, -0.01032, 0.35318]
      size: [0.5, 0.8]
      thickness: 0.03
    obstacles:
    - name: box_floor
      kind: box
      size: [0.1840681243112749, 0.1840681243112749, 0.01]
      X_W:
        xyz: [0.2305, -0.00793, 0.35818]
        rpy_deg: [0.0, 0.0, 11.694]
    - name: box_wall0
      kind: box
      size: [0.01, 0.1840681243112749, 0.033]
      X_W:
        xyz: [0.31573, 0.00971, 0.37968]
        rpy_deg: [0.0, 0.0, 11.694]
    - name: box_wall1
      kind: box
      size: [0.01, 0.1840681243112749, 0.033]
      X_W:
        xyz: [0.14527, -0.02557, 0.37968]
        rpy_deg: [0.0, 0.0, 11.694]
    - name: box_wall2
      kind: box
      size: [0.1640681243112749, 0.01, 0.033]
      X_W:
        xyz: [0.21286, 0.0773, 0.37968]
        rpy_deg: [0.0, 0.0, 11.694]
    - name: box_wall3
      kind: box
      size: [0.1640681243112749, 0.01, 0.033]
      X_W:
        xyz: [0.24814, -0.09316, 0.37968]
        rpy_deg: [0.0, 0.0, 11.694]
    objects:
    - name: target
      kind: box
      size: [0.0399, 0.0551, 0.0796]
      mass: 0.1
      X_W: &id006
        xyz: [0.2305, -0.00793, 0.40298]
        rpy_deg: [0.0, 0.0, -88.634]
      place: *id006
      color: [0.85, 0.15, 0.15, 1.0]
    default_object: target
- id: box_006
  index: 6
  seed: [20261214, 2, 6]
  target: target
  feasibility: feasible
  reason: 'pre-screen: RRTConnect: exact solution'
  q_start: [-0.181661622, 1.234825337, -2.778326843, 3.205266289, 1.912110327, -0.191701586]
  finger_open: 0.03525
  goals:
  - [1.396752028, 0.107450548, -2.844008524, 2.262728328, 1.578861639, -0.319538528]
  - [1.37587292, 0.045493149, -2.787534588, 2.281877216, 1.576155904, -0.3100742]
  - [1.375981923, 0.004535553, -2.745407708, 2.363687799, 1.824377522, -0.321621115]
  grasps:
  - [1.220937697, 0.110796859, -2.958669064, 2.42515168, 1.613308201, -0.19812671]
  - [1.205785287, 0.048918937, -2.903961726, 2.439321898, 1.61592552, -0.190159504]
  - [1.221028188, 0.049679163, -2.892358243, 2.479384117, 1.865731852, -0.210630193]
  witness:
  - [-0.181661622, 1.234825337, -2.778326843, 3.205266289, 1.912110327, -0.191701586]
  - [0.310195602, 0.855624727, -2.553144781, 3.119260259, 1.775295452, -0.167594422]
  - [1.345331039, 0.102337027, -2.47339459, 2.604988263, 1.540263671, -0.219459312]
  - [1.396752028, 0.107450548, -2.844008524, 2.262728328, 1.578861639, -0.319538528]
  stats: {grasp_poses: 144, poses_with_ik: 8, ik_candidates: 6, pre_free: 4, grasp_free: 3, goals: 3, prescreen_s: 0.115, direct: false}
  scene:
    name: box_006
    description: 'box: the target inside an open-top box on a table'
    robot:
      X_WB:
        xyz: [0.0, 0.0, 1.0]
        rpy_deg: [0, 0, 0]
    tables:
    - name: table
      top_center: [0.17414, 0.24429, 0.3358]
      size: [0.5, 0.8]
      thickness: 0.03
    obstacles:
    - name: box_floor
      kind: box
      size: [0.14416114007562772, 0.14416114007562772, 0.01]
      X_W:
        xyz: [0.15113, 0.21201, 0.3408]
        rpy_deg: [0.0, 0.0, 47.411]
    - name: box_wall0
      kind: box
      size: [0.01, 0.14416114007562772, 0.0309]
      X_W:
        xyz: [0.19653, 0.2614, 0.36125]
        rpy_deg: [0.0, 0.0, 47.411]
    - name: box_wall1
      kind: box
      size: [0.01, 0.14416114007562772, 0.0309]
      X_W:
        xyz: [0.10574, 0.16263, 0.36125]
        rpy_deg: [0.0, 0.0, 47.411]
    - name: box_wall2
      kind: box
      size: [0.12416114007562772, 0.01, 0.0309]
      X_W:
        xyz: [0.10175, 0.25741, 0.36125]
        rpy_deg: [0.0, 0.0, 47.411]
    - name: box_wall3
      kind: box
      size: [0.12416114007562772, 0.01, 0.0309]
      X_W:
        xyz: [0.20052, 0.16662, 0.36125]
        rpy_deg: [0.0, 0.0, 47.411]
    objects:
    - name: target
      kind: box
      size: [0.0505, 0.0506, 0.0879]
      mass: 0.1
      X_W: &id007
        xyz: [0.15113, 0.21201, 0.38975]
        rpy_deg: [0.0, 0.0, 27.169]
      place: *id007
      color: [0.85, 0.15, 0.15, 1.0]
    default_object: target
- id: box_007
  index: 7
  seed: [20261214, 2, 7]
  target: target
  feasibility: feasible
  reason: 'pre-screen: RRTConnect: exact solution'
  q_start: [0.035729499, 1.124609584, -2.705320904, 3.10799721, 1.704867407, -0.182863254]
  finger_open: 0.03035
  goals:
  - [-0.024705636, 0.01445423, -2.554908516, 3.135445505, 1.493269037, -0.004014549]
  grasps:
  - [-0.026417324, 0.014901407, -2.715306463, 3.136930503, 1.653212845, -0.002298774]
  witness:
  - [0.035729499, 1.124609584, -2.705320904, 3.10799721, 1.704867407, -0.182863254]
  - [0.098689092, 0.203208997, -2.380141087, 2.716400138, 1.488668346, -0.111968282]
  - [-0.024705636, 0.01445423, -2.554908516, 3.135445505, 1.493269037, -0.004014549]
  stats: {grasp_poses: 144, poses_with_ik: 7, ik_candidates: 4, pre_free: 1, grasp_free: 1, goals: 1, prescreen_s: 0.067, direct: false}
  scene:
    name: box_007
    description: 'box: the target inside an open-top box on a table'
    robot:
      X_WB:
        xyz: [0.0, 0.0, 1.0]
        rpy_deg: [0, 0, 0]
    tables:
    - name: table
      top_center: [0.29988, -0.00859, 0.35836]
      size: [0.5, 0.8]
      thickness: 0.03
    obstacles:
    - name: box_floor
      kind: box
      size: [0.1533348522301993, 0.1533348522301993, 0.01]
      X_W:
        xyz: [0.24341, -0.00697, 0.36336]
        rpy_deg: [0.0, 0.0, 9.063]
    - name: box_wall0
      kind: box
      size: [0.01, 0.1533348522301993, 0.0368]
      X_W:
        xyz: [0.31418, 0.00432, 0.38677]
        rpy_deg: [0.0, 0.0, 9.063]
    - name: box_wall1
      kind: box
      size: [0.01, 0.1533348522301993, 0.0368]
      X_W:
        xyz: [0.17264, -0.01826, 0.38677]
        rpy_deg: [0.0, 0.0, 9.063]
    - name: box_wall2
      kind: box
      size: [0.1333348522301993, 0.01, 0.0368]
      X_W:
        xyz: [0.23212, 0.0638, 0.38677]
        rpy_deg: [0.0, 0.0, 9.063]
    - name: box_wall3
      kind: box
      size: [0.1333348522301993, 0.01, 0.0368]
      X_W:
        xyz: [0.2547, -0.07774, 0.38677]
        rpy_deg: [0.0, 0.0, 9.063]
    objects:
    - name: target
      kind: box
      size: [0.0407, 0.0458, 0.0879]
      mass: 0.1
      X_W: &id008
        xyz: [0.24341, -0.00697, 0.41231]
        rpy_deg: [0.0, 0.0, 88.179]
      place: *id008
      color: [0.85, 0.15, 0.15, 1.0]
    default_object: target
