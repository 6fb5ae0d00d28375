# Planning benchmark suite 'clutter' (generated; do not edit by hand).
# Regenerate: python -m kejia_arm.planning.benchmark_suites --write --suite clutter --problems 8 --seed 20261214
# Each problem's 'scene' is a scene mapping (planning/scene.py); angles in rad.
benchmark_suite: clutter
format: 1
generator: {seed: 20261214, problems: 8, prescreen_timeout: 3.0, max_goals: 6, format: 1}
feasibility_counts: {feasible: 5, infeasible: 3, unknown: 0}
problems:
- id: clutter_000
  index: 0
  seed: [20261214, 5, 0]
  target: target
  feasibility: feasible
  reason: 'pre-screen: RRTConnect: exact solution'
  q_start: [-0.177906431, 0.880597922, -2.729617252, 2.997666513, 1.952395437, 0.078768346]
  finger_open: 0.0297
  goals:
  - [-0.485083196, 0.03096083, -2.431715747, 3.317109927, 1.630104268, 0.167447096]
  grasps:
  - [-0.420947838, 0.055766513, -2.598996081, 3.274499464, 1.764749087, 0.105760969]
  witness:
  - [-0.177906431, 0.880597922, -2.729617252, 2.997666513, 1.952395437, 0.078768346]
  - [-0.307527348, 0.44472221, -2.311514868, 3.141756311, 1.649043744, 0.024646306]
  - [-0.485083196, 0.03096083, -2.431715747, 3.317109927, 1.630104268, 0.167447096]
  stats: {grasp_poses: 168, poses_with_ik: 8, ik_candidates: 7, pre_free: 1, grasp_free: 1, goals: 1, prescreen_s: 0.08, direct: false}
  scene:
    name: clutter_000
    description: 'clutter: the target among box and cylinder obstacles on a table'
    robot:
      X_WB:
        xyz: [0.0, 0.0, 1.0]
        rpy_deg: [0, 0, 0]
    tables:
    - name: table
      top_center: [0.27547, -0.11882, 0.36115]
      size: [0.5, 0.8]
      thickness: 0.03
    obstacles:
    - name: clutter0
      kind: cylinder
      radius: 0.0279
      length: 0.0884
      X_W:
        xyz: [0.06968, -0.11908, 0.40533]
        rpy_deg: [0.0, 0.0, 0.0]
    - name: clutter1
      kind: cylinder
      radius: 0.0231
      length: 0.0985
      X_W:
        xyz: [0.21775, -0.21928, 0.41041]
        rpy_deg: [0.0, 0.0, 0.0]
    - name: clutter2
      kind: box
      size: [0.035, 0.0451, 0.08]
      X_W:
        xyz: [0.26129, 0.11852, 0.40117]
        rpy_deg: [0.0, 0.0, 86.588]
    - name: clutter3
      kind: cylinder
      radius: 0.0262
      length: 0.0989
      X_W:
        xyz: [0.296, -0.08115, 0.4106]
        rpy_deg: [0.0, 0.0, 0.0]
    - name: clutter4
      kind: box
      size: [0.0397, 0.0511, 0.1117]
      X_W:
        xyz: [0.13712, 0.06547, 0.417]
        rpy_deg: [0.0, 0.0, -19.225]
    - name: clutter5
      kind: box
      size: [0.0376, 0.0499, 0.0653]
      X_W:
        xyz: [0.31834, 0.02209, 0.39378]
        rpy_deg: [0.0, 0.0, -30.909]
    objects:
    - name: target
      kind: box
      size: [0.0435, 0.0394, 0.0749]
      mass: 0.1
      X_W: &id001
        xyz: [0.17795, -0.06337, 0.3986]
        rpy_deg: [0.0, 0.0, 76.478]
      place: *id001
      color: [0.85, 0.15, 0.15, 1.0]
    default_object: target
- id: clutter_001
  index: 1
  seed: [20261214, 5, 1]
  target: target
  feasibility: infeasible
  reason: no grasp pose of the target has an in-limit IK solution
  q_start: [-0.245646343, 1.157311507, -2.830758498, 3.269252869, 1.830604244, -0.153772173]
  finger_open: 0.04
  goals: []
  grasps: []
  witness: null
  stats: {grasp_poses: 168, poses_with_ik: 17, ik_candidates: 0}
  scene:
    name: clutter_001
    description: 'clutter: the target among box and cylinder obstacles on a table'
    robot:
      X_WB:
        xyz: [0.0, 0.0, 1.0]
        rpy_deg: [0, 0, 0]
    tables:
    - name: table
      top_center: [0.16397, -0.25122, 0.3591]
      size: [0.5, 0.8]
      thickness: 0.03
    obstacles:
    - name: clutter0
      kind: cylinder
      radius: 0.0167
      length: 0.0879
      X_W:
        xyz: [-0.00483, -0.22656, 0.40307]
        rpy_deg: [0.0, 0.0, 0.0]
    - name: clutter1
      kind: cylinder
      radius: 0.0235
      length: 0.0627
      X_W:
        xyz: [0.13108, -0.29598, 0.39044]
        rpy_deg: [0.0, 0.0, 0.0]
    - name: clutter2
      kind: box
      size: [0.031, 0.0595, 0.1008]
      X_W:
        xyz: [0.229, -0.02944, 0.40948]
        rpy_deg: [0.0, 0.0, 45.549]
    - name: clutter3
      kind: cylinder
      radius: 0.0272
      length: 0.0676
      X_W:
        xyz: [0.14198, -0.02183, 0.39292]
        rpy_deg: [0.0, 0.0, 0.0]
    objects:
    - name: target
      kind: box
      size: [0.0482, 0.0369, 0.071]
      mass: 0.1
      X_W: &id002
        xyz: [0.08918, -0.19004, 0.3946]
        rpy_deg: [0.0, 0.0, 58.566]
      place: *id002
      color: [0.85, 0.15, 0.15, 1.0]
    default_object: target
- id: clutter_002
  index: 2
  seed: [20261214, 5, 2]
  target: target
  feasibility: infeasible
  reason: no grasp pose of the target has an in-limit IK solution
  q_start: [-0.22030614, 1.219966799, -2.728146888, 3.29242436, 1.909546472, -0.192489353]
  finger_open: 0.04
  goals: []
  grasps: []
  witness: null
  stats: {grasp_poses: 144, poses_with_ik: 8, ik_candidates: 0}
  scene:
    name: clutter_002
    description: 'clutter: the target among box and cylinder obstacles on a table'
    robot:
      X_WB:
        xyz: [0.0, 0.0, 1.0]
        rpy_deg: [0, 0, 0]
    tables:
    - name: table
      top_center: [0.25909, 0.15124, 0.35195]
      size: [0.5, 0.8]
      thickness: 0.03
    obstacles:
    - name: clutter0
      kind: box
      size: [0.0424, 0.0571, 0.101]
      X_W:
        xyz: [0.1649, 0.00398, 0.40247]
        rpy_deg: [0.0, 0.0, -37.311]
    - name: clutter1
      kind: cylinder
      radius: 0.0252
      length: 0.0551
      X_W:
        xyz: [0.27658, -0.09168, 0.37948]
        rpy_deg: [0.0, 0.0, 0.0]
    - name: clutter2
      kind: box
      size: [0.0545, 0.0428, 0.1196]
      X_W:
        xyz: [0.13514, 0.30016, 0.41173]
        rpy_deg: [0.0, 0.0, -75.66]
    - name: clutter3
      kind: cylinder
      radius: 0.0253
      length: 0.1179
      X_W:
        xyz: [0.11794, 0.21539, 0.41091]
        rpy_deg: [0.0, 0.0, 0.0]
    - name: clutter4
      kind: box
      size: [0.0394, 0.0315, 0.0555]
      X_W:
        xyz: [0.24279, 0.01277, 0.37972]
        rpy_deg: [0.0, 0.0, -75.485]
    objects:
    - name: target
      kind: box
      size: [0.0352, 0.0553, 0.0841]
      mass: 0.1
      X_W: &id003
        xyz: [0.15827, 0.10572, 0.394]
        rpy_deg: [0.0, 0.0, -77.793]
      place: *id003
      color: [0.85, 0.15, 0.15, 1.0]
    default_object: target
- id: clutter_003
  index: 3
  seed: [20261214, 5, 3]
  target: target
  feasibility: infeasible
  reason: every pre-grasp configuration collides (or leaves the limits)
  q_start: [-0.165591047, 1.100899686, -2.573741309, 3.058209355, 1.803415912, 0.17920412]
  finger_open: 0.0304
  goals: []
  grasps: []
  witness: null
  stats: {grasp_poses: 132, poses_with_ik: 7, ik_candidates: 5, pre_free: 0}
  scene:
    name: clutter_003
    description: 'clutter: the target among box and cylinder obstacles on a table'
    robot:
      X_WB:
        xyz: [0.0, 0.0, 1.0]
        rpy_deg: [0, 0, 0]
    tables:
    - name: table
      top_center: [0.16565, 0.25012, 0.36176]
      size: [0.5, 0.8]
      thickness: 0.03
    obstacles:
    - name: clutter0
      kind: box
      size: [0.0595, 0.0404, 0.1106]
      X_W:
        xyz: [0.24657, 0.0281, 0.41708]
        rpy_deg: [0.0, 0.0, -35.059]
    - name: clutter1
      kind: box
      size: [0.0568, 0.0324, 0.064]
      X_W:
        xyz: [0.06738, 0.26209, 0.39377]
        rpy_deg: [0.0, 0.0, 20.235]
    - name: clutter2
      kind: cylinder
      radius: 0.0159
      length: 0.0857
      X_W:
        xyz: [0.17314, 0.08332, 0.40459]
        rpy_deg: [0.0, 0.0, 0.0]
    - name: clutter3
      kind: cylinder
      radius: 0.0238
      length: 0.0919
      X_W:
        xyz: [0.26199, 0.14563, 0.40769]
        rpy_deg: [0.0, 0.0, 0.0]
    - name: clutter4
      kind: cylinder
      radius: 0.0235
      length: 0.0917
      X_W:
        xyz: [0.04011, 0.17845, 0.40759]
        rpy_deg: [0.0, 0.0, 0.0]
    - name: clutter5
      kind: cylinder
      radius: 0.0176
      length: 0.0699
      X_W:
        xyz: [0.30774, 0.08274, 0.39669]
        rpy_deg: [0.0, 0.0, 0.0]
    - name: clutter6
      kind: box
      size: [0.0585, 0.0314, 0.0925]
      X_W:
        xyz: [0.08766, 0.11918, 0.40799]
        rpy_deg: [0.0, 0.0, -6.907]
    objects:
    - name: target
      kind: box
      size: [0.0408, 0.0549, 0.0992]
      mass: 0.1
      X_W: &id004
        xyz: [0.13579, 0.20344, 0.41136]
        rpy_deg: [0.0, 0.0, 31.601]
      place: *id004
      color: [0.85, 0.15, 0.15, 1.0]
    default_object: target
- id: clutter_004
  index: 4
  seed: [20261214, 5, 4]
  target: target
  feasibility: feasible
  reason: 'pre-screen: RRTConnect: exact solution'
  q_start: [0.219899402, 0.922202331, -2.662377897, 3.11652289, 1.836745813, 0.057147892]
  finger_open: 0.0388
  goals:
  - [-1.562865717, 0.086036464, -2.724060634, 4.35247996, 1.673462138, 0.486537884]
  - [-0.605521852, 0.042022897, -2.489400924, 2.759643259, 1.453911243, -0.278960873]
  - [-1.533933789, 0.027330904, -2.666536453, 4.327727661, 1.660901212, 0.480336049]
  - [-1.320462434, 0.00244814, -2.514195765, 3.810403733, 1.618333518, 0.435345843]
  grasps:
  - [-1.300617196, 0.096203095, -2.803467195, 4.125704762, 1.599414626, 0.371268045]
  - [-0.727142395, 0.031173136, -2.636062254, 2.865623064, 1.580178513, -0.161575674]
  - [-1.277613633, 0.036151836, -2.747899147, 4.105051447, 1.593968121, 0.362142133]
  - [-1.127746001, 0.014664217, -2.652765253, 3.658444945, 1.665005641, 0.278904322]
  witness:
  - [0.219899402, 0.922202331, -2.662377897, 3.11652289, 1.836745813, 0.057147892]
  - [-0.540552666, 0.519417635, -2.347339342, 3.454457317, 1.61472531, -0.210106573]
  - [-1.12386761, 0.220656916, -2.369425682, 2.689203862, 1.534083516, 0.019178911]
  - [-1.343366663, 0.15334669, -2.546743158, 3.520841911, 1.603772827, 0.252858398]
  - [-1.562865717, 0.086036464, -2.724060634, 4.35247996, 1.673462138, 0.486537884]
  stats: {grasp_poses: 408, poses_with_ik: 48, ik_candidates: 32, pre_free: 7, grasp_free: 4, goals: 4, prescreen_s: 0.188, direct: false}
  scene:
    name: clutter_004
    description: 'clutter: the target among box and cylinder obstacles on a table'
    robot:
      X_WB:
        xyz: [0.0, 0.0, 1.0]
        rpy_deg: [0, 0, 0]
    tables:
    - name: table
      top_center: [0.21715, -0.20699, 0.36235]
      size: [0.5, 0.8]
      thickness: 0.03
    obstacles:
    - name: clutter0
      kind: cylinder
      radius: 0.0253
      length: 0.0661
      X_W:
        xyz: [0.04955, -0.26193, 0.39542]
        rpy_deg: [0.0, 0.0, 0.0]
    - name: clutter1
      kind: box
      size: [0.0559, 0.0435, 0.0516]
      X_W:
        xyz: [0.21275, 0.02149, 0.38814]
        rpy_deg: [0.0, 0.0, -83.337]
    - name: clutter2
      kind: box
      size: [0.0511, 0.0519, 0.0781]
      X_W:
        xyz: [0.11761, -0.31568, 0.40141]
        rpy_deg: [0.0, 0.0, 48.273]
    - name: clutter3
      kind: box
      size: [0.0333, 0.0522, 0.0945]
      X_W:
        xyz: [0.20993, -0.06753, 0.40961]
        rpy_deg: [0.0, 0.0, -4.959]
    - name: clutter4
      kind: cylinder
      radius: 0.018
      length: 0.071
      X_W:
        xyz: [0.32071, 0.02744, 0.39784]
        rpy_deg: [0.0, 0.0, 0.0]
    - name: clutter5
      kind: cylinder
      radius: 0.0207
      length: 0.0696
      X_W:
        xyz: [0.1148, -0.06467, 0.39716]
        rpy_deg: [0.0, 0.0, 0.0]
    objects:
    - name: target
      kind: cylinder
      radius: 0.0288
      length: 0.0862
      mass: 0.1
      X_W: &id005
        xyz: [0.13999, -0.16567, 0.40545]
        rpy_deg: [0.0, 0.0, 31.408]
      place: *id005
      color: [0.85, 0.15, 0.15, 1.0]
    default_object: target
- id: clutter_005
  index: 5
  seed: [20261214, 5, 5]
  target: target
  feasibility: feasible
  reason: 'pre-screen: RRTConnect: exact solution'
  q_start: [-0.092956726, 1.27115115, -2.584965707, 3.325281633, 1.869430038, 0.215352711]
  finger_open: 0.0298
  goals:
  - [-0.895560946, 0.231829566, -2.899469764, 4.645759694, 1.831629617, 0.490943835]
  - [-0.873542869, 0.187138392, -2.843641761, 4.623532159, 1.820637279, 0.501603022]
  - [-0.873542869, 0.138773162, -2.786386607, 4.621276624, 1.819838397, 0.510739758]
  grasps:
  - [-0.600318776, 0.2637136, -2.95490692, 4.390811249, 1.707298973, 0.441812702]
  - [-0.579520147, 0.217570467, -2.899572973, 4.371376764, 1.695666617, 0.447579489]
  - [-0.579520147, 0.169409997, -2.841054039, 4.370168855, 1.692196397, 0.457413841]
  witness:
  - [-0.092956726, 1.27115115, -2.584965707, 3.325281633, 1.869430038, 0.215352711]
  - [-0.518335201, 0.458888129, -2.502570884, 3.274875859, 1.80573447, 0.287301911]
  - [-0.719342873, 0.232812796, -2.61639304, 3.672366515, 1.816745523, 0.365294102]
  - [-0.895560946, 0.231829566, -2.899469764, 4.645759694, 1.831629617, 0.490943835]
  stats: {grasp_poses: 164, poses_with_ik: 18, ik_candidates: 6, pre_free: 3, grasp_free: 3, goals: 3, prescreen_s: 0.222, direct: false}
  scene:
    name: clutter_005
    description: 'clutter: the target among box and cylinder obstacles on a table'
    robot:
      X_WB:
        xyz: [0.0, 0.0, 1.0]
        rpy_deg: [0, 0, 0]
    tables:
    - name: table
      top_center: [0.29571, -0.05055, 0.34517]
      size: [0.5, 0.8]
      thickness: 0.03
    obstacles:
    - name: clutter0
      kind: box
      size: [0.0591, 0.0418, 0.0789]
      X_W:
        xyz: [0.2147, 0.12312, 0.3846]
        rpy_deg: [0.0, 0.0, 33.483]
    - name: clutter1
      kind: cylinder
      radius: 0.0261
      length: 0.1177
      X_W:
        xyz: [0.11117, 0.08077, 0.40404]
        rpy_deg: [0.0, 0.0, 0.0]
    - name: clutter2
      kind: box
      size: [0.0361, 0.0365, 0.0952]
      X_W:
        xyz: [0.23571, -0.20979, 0.39276]
        rpy_deg: [0.0, 0.0, -24.221]
    - name: clutter3
      kind: cylinder
      radius: 0.0267
      length: 0.0683
      X_W:
        xyz: [0.28863, 0.14224, 0.37933]
        rpy_deg: [0.0, 0.0, 0.0]
    objects:
    - name: target
      kind: box
      size: [0.0456, 0.0396, 0.0759]
      mass: 0.1
      X_W: &id006
        xyz: [0.18293, -0.00797, 0.38312]
        rpy_deg: [0.0, 0.0, -47.723]
      place: *id006
      color: [0.85, 0.15, 0.15, 1.0]
    default_object: target
- id: clutter_006
  index: 6
  seed: [20261214, 5, 6]
  target: target
  feasibility: feasible
  reason: 'pre-screen: RRTConnect: exact solution'
  q_start: [-0.019092039, 1.061987673, -2.369286418, 2.944877357, 1.858643957, -0.052167482]
  finger_open: 0.03555
  goals:
  - [-0.715082984, 0.016581498, -2.467293838, 3.845011972, 1.589116714, 0.496024235]
  grasps:
  - [-0.491374548, 0.021370304, -2.600412191, 3.669098089, 1.617700176, 0.315201953]
  witness:
  - [-0.019092039, 1.061987673, -2.369286418, 2.944877357, 1.858643957, -0.052167482]
  - [-1.093179331, 0.213885285, -2.302847734, 3.737348555, 1.655693004, 0.28692975]
  - [-0.715082984, 0.016581498, -2.467293838, 3.845011972, 1.589116714, 0.496024235]
  stats: {grasp_poses: 140, poses_with_ik: 9, ik_candidates: 1, pre_free: 1, grasp_free: 1, goals: 1, prescreen_s: 0.296, direct: false}
  scene:
    name: clutter_006
    description: 'clutter: the target among box and cylinder obstacles on a table'
    robot:
      X_WB:
        xyz: [0.0, 0.0, 1.0]
        rpy_deg: [0, 0, 0]
    tables:
    - name: table
      top_center: [0.29999, -0.00241, 0.36002]
      size: [0.5, 0.8]
      thickness: 0.03
    obstacles:
    - name: clutter0
      kind: cylinder
      radius: 0.028
      length: 0.0599
      X_W:
        xyz: [0.22033, -0.17285, 0.38996]
        rpy_deg: [0.0, 0.0, 0.0]
    - name: clutter1
      kind: cylinder
      radius: 0.0173
      length: 0.1134
      X_W:
        xyz: [0.22786, 0.02374, 0.41671]
        rpy_deg: [0.0, 0.0, 0.0]
    - name: clutter2
      kind: box
      size: [0.048, 0.0423, 0.0941]
      X_W:
        xyz: [0.17203, 0.12541, 0.40706]
        rpy_deg: [0.0, 0.0, -47.643]
    - name: clutter3
      kind: cylinder
      radius: 0.0222
      length: 0.0686
      X_W:
        xyz: [0.13253, 0.0169, 0.39434]
        rpy_deg: [0.0, 0.0, 0.0]
    objects:
    - name: target
      kind: box
      size: [0.0511, 0.0588, 0.0841]
      mass: 0.1
      X_W: &id007
        xyz: [0.19053, -0.04372, 0.40207]
        rpy_deg: [0.0, 0.0, 7.34]
      place: *id007
      color: [0.85, 0.15, 0.15, 1.0]
    default_object: target
- id: clutter_007
  index: 7
  seed: [20261214, 5, 7]
  target: target
  feasibility: feasible
  reason: 'pre-screen: RRTConnect: exact solution'
  q_start: [0.108760915, 1.207661599, -2.746393106, 3.391523369, 1.945689194, -0.033882843]
  finger_open: 0.02825
  goals:
  - [0.458818999, 0.221882249, -2.715957794, 3.707681905, 1.559414844, 0.382855569]
  - [0.499018104, 0.138752105, -2.639603195, 3.675178989, 1.552576743, 0.358732196]
  - [0.573768073, 0.054416498, -2.602225503, 3.535102522, 1.822838427, 0.308250827]
  grasps:
  - [0.635330225, 0.225596247, -2.859689539, 3.563448625, 1.636724112, 0.231847817]
  - [0.658842146, 0.142409542, -2.784939043, 3.543782802, 1.639912736, 0.218047491]
  - [0.684301523, 0.106450172, -2.774826719, 3.469030274, 1.91574801, 0.208806276]
  witness:
  - [0.108760915, 1.207661599, -2.746393106, 3.391523369, 1.945689194, -0.033882843]
  - [-0.240812496, 0.676186478, -2.290717892, 3.28825641, 1.50727427, 0.243758623]
  - [0.458818999, 0.221882249, -2.715957794, 3.707681905, 1.559414844, 0.382855569]
  stats: {grasp_poses: 168, poses_with_ik: 12, ik_candidates: 11, pre_free: 5, grasp_free: 5, goals: 3, prescreen_s: 0.102, direct: false}
  scene:
    name: clutter_007
    description: 'clutter: the target among box and cylinder obstacles on a table'
    robot:
      X_WB:
        xyz: [0.0, 0.0, 1.0]
        rpy_deg: [0, 0, 0]
    tables:
    - name: table
      top_center: [0.18163, 0.23877, 0.33681]
      size: [0.5, 0.8]
      thickness: 0.03
    obstacles:
    - name: clutter0
      kind: box
      size: [0.0562, 0.036, 0.0968]
      X_W:
        xyz: [0.04457, 0.15474, 0.38523]
        rpy_deg: [0.0, 0.0, -39.918]
    - name: clutter1
      kind: cylinder
      radius: 0.0299
      length: 0.0928
      X_W:
        xyz: [0.2911, 0.15277, 0.38323]
        rpy_deg: [0.0, 0.0, 0.0]
    - name: clutter2
      kind: cylinder
      radius: 0.0166
      length: 0.1164
      X_W:
        xyz: [-0.03308, 0.19364, 0.39501]
        rpy_deg: [0.0, 0.0, 0.0]
    - name: clutter3
      kind: cylinder
      radius: 0.0189
      length: 0.0759
      X_W:
        xyz: [0.00637, 0.314, 0.37474]
        rpy_deg: [0.0, 0.0, 0.0]
    - name: clutter4
      kind: box
      size: [0.0516, 0.0302, 0.1038]
      X_W:
        xyz: [0.22269, 0.22321, 0.38869]
        rpy_deg: [0.0, 0.0, 17.085]
    objects:
    - name: target
      kind: box
      size: [0.037, 0.0365, 0.0702]
      mass: 0.1
      X_W: &id008
        xyz: [0.13828, 0.15645, 0.37191]
        rpy_deg: [0.0, 0.0, -25.449]
      place: *id008
      color: [0.85, 0.15, 0.15, 1.0]
    default_object: target
