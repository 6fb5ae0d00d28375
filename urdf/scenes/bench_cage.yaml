# Planning benchmark suite 'cage' (generated; do not edit by hand).
# Regenerate: python -m kejia_arm.planning.benchmark_suites --write --suite cage --problems 8 --seed 20261214
# Each problem's 'scene' is a scene mapping (planning/scene.py); angles in rad.
benchmark_suite: cage
format: 1
generator: {seed: 20261214, problems: 8, prescreen_timeout: 3.0, max_goals: 6, format: 1}
feasibility_counts: {feasible: 4, infeasible: 4, unknown: 0}
problems:
- id: cage_000
  index: 0
  seed: [20261214, 4, 0]
  target: target
  feasibility: infeasible
  reason: every pre-grasp configuration collides (or leaves the limits)
  q_start: [0.08302318, 0.803526945, -2.726458076, 3.341277114, 2.091305878, 0.210762752]
  finger_open: 0.03545
  goals: []
  grasps: []
  witness: null
  stats: {grasp_poses: 156, poses_with_ik: 17, ik_candidates: 9, pre_free: 0}
  scene:
    name: cage_000
    description: 'cage: posts, a partial roof and bars around the target, open toward the arm'
    robot:
      X_WB:
        xyz: [0.0, 0.0, 1.0]
        rpy_deg: [0, 0, 0]
    tables:
    - name: table
      top_center: [0.29628, 0.04709, 0.34258]
      size: [0.5, 0.8]
      thickness: 0.03
    obstacles:
    - name: post0
      kind: cylinder
      radius: 0.008
      length: 0.178
      X_W:
        xyz: [0.28833, 0.13936, 0.4316]
        rpy_deg: [0.0, 0.0, 0.0]
    - name: post1
      kind: cylinder
      radius: 0.008
      length: 0.178
      X_W:
        xyz: [0.31733, -0.04311, 0.4316]
        rpy_deg: [0.0, 0.0, 0.0]
    - name: post2
      kind: cylinder
      radius: 0.008
      length: 0.178
      X_W:
        xyz: [0.10586, 0.11036, 0.4316]
        rpy_deg: [0.0, 0.0, 0.0]
    - name: post3
      kind: cylinder
      radius: 0.008
      length: 0.178
      X_W:
        xyz: [0.13486, -0.07211, 0.4316]
        rpy_deg: [0.0, 0.0, 0.0]
    - name: roof
      kind: box
      size: [0.0941, 0.2148, 0.01]
      X_W:
        xyz: [0.2712, 0.0431, 0.52562]
        rpy_deg: [0.0, 0.0, 9.03]
    - name: bar0
      kind: box
      size: [0.012, 0.1848, 0.012]
      X_W:
        xyz: [0.30283, 0.04813, 0.43034]
        rpy_deg: [0.0, 0.0, 9.03]
    - name: bar1
      kind: box
      size: [0.1848, 0.012, 0.012]
      X_W:
        xyz: [0.19709, 0.12486, 0.43034]
        rpy_deg: [0.0, 0.0, 9.03]
    objects:
    - name: target
      kind: box
      size: [0.0509, 0.0565, 0.0724]
      mass: 0.1
      X_W: &id001
        xyz: [0.21159, 0.03363, 0.37878]
        rpy_deg: [0.0, 0.0, 68.345]
      place: *id001
      color: [0.85, 0.15, 0.15, 1.0]
    default_object: target
- id: cage_001
  index: 1
  seed: [20261214, 4, 1]
  target: target
  feasibility: feasible
  reason: 'pre-screen: RRTConnect: exact solution'
  q_start: [-0.152932135, 1.27901458, -2.799936463, 2.895541758, 2.026540704, -0.213354487]
  finger_open: 0.0331
  goals:
  - [0.895929356, 0.089158636, -2.71256524, 3.272476025, 1.581107454, 0.07471196]
  - [1.172812113, 0.080159224, -2.721968131, 2.807757794, 1.625394476, -0.182331786]
  - [0.649417986, 0.060395297, -2.745034935, 3.70787019, 1.718070788, 0.276852041]
  - [0.904058902, 0.026049955, -2.677546488, 3.26553631, 1.608470579, 0.067245401]
  - [1.152996495, 0.018229383, -2.686603963, 2.824139189, 1.647599454, -0.165018549]
  - [0.679582756, 0.000914522, -2.708814303, 3.684254698, 1.731003685, 0.253282525]
  grasps:
  - [0.928660864, 0.103681819, -2.880666069, 3.245540268, 1.731981766, 0.042736104]
  - [1.091934501, 0.100072778, -2.887262323, 2.872570341, 1.754222425, -0.106708437]
  - [0.776139344, 0.0918109, -2.903512541, 3.61083539, 1.804305645, 0.169968349]
  - [0.933724874, 0.045276795, -2.847826203, 3.24154779, 1.757236526, 0.038331872]
  - [1.079181644, 0.042249407, -2.854013204, 2.882505411, 1.776828026, -0.095961737]
  - [0.796951078, 0.035287463, -2.869252106, 3.594958937, 1.821337757, 0.153746167]
  witness:
  - [-0.152932135, 1.27901458, -2.799936463, 2.895541758, 2.026540704, -0.213354487]
  - [-0.0054293, 0.915237003, -2.576187927, 3.277547137, 1.854198291, -0.096708208]
  - [0.519001445, 0.320309031, -2.532502316, 3.46601427, 1.631481666, 0.047325016]
  - [0.895929356, 0.089158636, -2.71256524, 3.272476025, 1.581107454, 0.07471196]
  stats: {grasp_poses: 408, poses_with_ik: 50, ik_candidates: 41, pre_free: 6, grasp_free: 6, goals: 6, prescreen_s: 0.179, direct: false}
  scene:
    name: cage_001
    description: 'cage: posts, a partial roof and bars around the target, open toward the arm'
    robot:
      X_WB:
        xyz: [0.0, 0.0, 1.0]
        rpy_deg: [0, 0, 0]
    tables:
    - name: table
      top_center: [0.16845, 0.24824, 0.33737]
      size: [0.5, 0.8]
      thickness: 0.03
    obstacles:
    - name: post0
      kind: cylinder
      radius: 0.008
      length: 0.1552
      X_W:
        xyz: [0.12182, 0.34122, 0.41499]
        rpy_deg: [0.0, 0.0, 0.0]
    - name: post1
      kind: cylinder
      radius: 0.008
      length: 0.1552
      X_W:
        xyz: [0.27208, 0.23925, 0.41499]
        rpy_deg: [0.0, 0.0, 0.0]
    - name: post2
      kind: cylinder
      radius: 0.008
      length: 0.1552
      X_W:
        xyz: [0.01986, 0.19096, 0.41499]
        rpy_deg: [0.0, 0.0, 0.0]
    - name: post3
      kind: cylinder
      radius: 0.008
      length: 0.1552
      X_W:
        xyz: [0.17011, 0.08899, 0.41499]
        rpy_deg: [0.0, 0.0, 0.0]
    - name: roof
      kind: box
      size: [0.1014, 0.2116, 0.01]
      X_W:
        xyz: [0.1769, 0.26069, 0.4976]
        rpy_deg: [0.0, 0.0, 55.84]
    - name: bar0
      kind: box
      size: [0.012, 0.1816, 0.012]
      X_W:
        xyz: [0.19695, 0.29023, 0.41464]
        rpy_deg: [0.0, 0.0, 55.84]
    objects:
    - name: target
      kind: cylinder
      radius: 0.0231
      length: 0.0899
      mass: 0.1
      X_W: &id002
        xyz: [0.14597, 0.2151, 0.38232]
        rpy_deg: [0.0, 0.0, -39.738]
      place: *id002
      color: [0.85, 0.15, 0.15, 1.0]
    default_object: target
- id: cage_002
  index: 2
  seed: [20261214, 4, 2]
  target: target
  feasibility: feasible
  reason: 'pre-screen: RRTConnect: exact solution'
  q_start: [-0.092250478, 1.225587618, -2.650884342, 2.954970821, 2.082191954, -0.202615173]
  finger_open: 0.0307
  goals:
  - [-0.147504376, 0.088904662, -2.654939767, 3.042545665, 1.521917018, -0.062190022]
  - [-0.153855309, 0.028235119, -2.621351914, 3.04813268, 1.548548044, -0.056214942]
  grasps:
  - [-0.174309134, 0.09392914, -2.817479499, 3.065412317, 1.677705174, -0.035684572]
  - [-0.178085673, 0.037866393, -2.786275961, 3.068482498, 1.702384009, -0.032320831]
  witness:
  - [-0.092250478, 1.225587618, -2.650884342, 2.954970821, 2.082191954, -0.202615173]
  - [-0.499254386, 1.142950315, -2.351510104, 3.341447471, 1.897736729, -0.060914367]
  - [-0.906258294, 1.060313012, -2.052135867, 3.727924122, 1.713281505, 0.080786439]
  - [-1.096562893, 0.708873824, -1.993030829, 4.031060256, 1.674433933, 0.19057292]
  - [-0.622033634, 0.398889243, -2.323985298, 3.53680296, 1.598175475, 0.064191449]
  - [-0.147504376, 0.088904662, -2.654939767, 3.042545665, 1.521917018, -0.062190022]
  stats: {grasp_poses: 432, poses_with_ik: 60, ik_candidates: 47, pre_free: 2, grasp_free: 2, goals: 2, prescreen_s: 0.233, direct: false}
  scene:
    name: cage_002
    description: 'cage: posts, a partial roof and bars around the target, open toward the arm'
    robot:
      X_WB:
        xyz: [0.0, 0.0, 1.0]
        rpy_deg: [0, 0, 0]
    tables:
    - name: table
      top_center: [0.29345, -0.06233, 0.34868]
      size: [0.5, 0.8]
      thickness: 0.03
    obstacles:
    - name: post0
      kind: cylinder
      radius: 0.008
      length: 0.1498
      X_W:
        xyz: [0.32501, 0.0043, 0.42357]
        rpy_deg: [0.0, 0.0, 0.0]
    - name: post1
      kind: cylinder
      radius: 0.008
      length: 0.1498
      X_W:
        xyz: [0.29521, -0.13603, 0.42357]
        rpy_deg: [0.0, 0.0, 0.0]
    - name: post2
      kind: cylinder
      radius: 0.008
      length: 0.1498
      X_W:
        xyz: [0.18469, 0.0341, 0.42357]
        rpy_deg: [0.0, 0.0, 0.0]
    - name: post3
      kind: cylinder
      radius: 0.008
      length: 0.1498
      X_W:
        xyz: [0.15489, -0.10622, 0.42357]
        rpy_deg: [0.0, 0.0, 0.0]
    - name: roof
      kind: box
      size: [0.1023, 0.1735, 0.01]
      X_W:
        xyz: [0.27474, -0.05835, 0.50347]
        rpy_deg: [0.0, 0.0, -11.991]
    - name: bar0
      kind: box
      size: [0.012, 0.1435, 0.012]
      X_W:
        xyz: [0.31011, -0.06586, 0.40863]
        rpy_deg: [0.0, 0.0, -11.991]
    - name: bar1
      kind: box
      size: [0.1435, 0.012, 0.012]
      X_W:
        xyz: [0.22505, -0.12112, 0.40863]
        rpy_deg: [0.0, 0.0, -11.991]
    objects:
    - name: target
      kind: cylinder
      radius: 0.0207
      length: 0.0855
      mass: 0.1
      X_W: &id003
        xyz: [0.23995, -0.05096, 0.39143]
        rpy_deg: [0.0, 0.0, 15.119]
      place: *id003
      color: [0.85, 0.15, 0.15, 1.0]
    default_object: target
- id: cage_003
  index: 3
  seed: [20261214, 4, 3]
  target: target
  feasibility: feasible
  reason: 'pre-screen: RRTConnect: exact solution'
  q_start: [-0.093125061, 1.224473255, -2.495243832, 3.052024924, 1.8502237, 0.156551952]
  finger_open: 0.0331
  goals:
  - [0.110108518, 0.068580626, -2.492689869, 3.71514312, 1.503041633, 0.424601826]
  - [0.875491934, 0.075508001, -2.489170851, 2.616680974, 1.472866573, -0.395206806]
  grasps:
  - [0.300969743, 0.061337992, -2.630690648, 3.556730469, 1.576133061, 0.254941984]
  - [0.698098093, 0.064082832, -2.628396341, 2.766898551, 1.561416627, -0.232731003]
  witness:
  - [-0.093125061, 1.224473255, -2.495243832, 3.052024924, 1.8502237, 0.156551952]
  - [-0.696508097, 1.298972768, -2.639853001, 3.780754127, 1.574472111, -0.121065794]
  - [-0.536057255, 0.619034568, -2.559828161, 4.196480869, 1.771947171, 0.210928326]
  - [0.110108518, 0.068580626, -2.492689869, 3.71514312, 1.503041633, 0.424601826]
  stats: {grasp_poses: 384, poses_with_ik: 62, ik_candidates: 17, pre_free: 3, grasp_free: 3, goals: 2, prescreen_s: 0.142, direct: false}
  scene:
    name: cage_003
    description: 'cage: posts, a partial roof and bars around the target, open toward the arm'
    robot:
      X_WB:
        xyz: [0.0, 0.0, 1.0]
        rpy_deg: [0, 0, 0]
    tables:
    - name: table
      top_center: [0.26192, 0.14627, 0.3372]
      size: [0.5, 0.8]
      thickness: 0.03
    obstacles:
    - name: post0
      kind: cylinder
      radius: 0.008
      length: 0.1609
      X_W:
        xyz: [0.20184, 0.20653, 0.41763]
        rpy_deg: [0.0, 0.0, 0.0]
    - name: post1
      kind: cylinder
      radius: 0.008
      length: 0.1609
      X_W:
        xyz: [0.28171, 0.0635, 0.41763]
        rpy_deg: [0.0, 0.0, 0.0]
    - name: post2
      kind: cylinder
      radius: 0.008
      length: 0.1609
      X_W:
        xyz: [0.05881, 0.12666, 0.41763]
        rpy_deg: [0.0, 0.0, 0.0]
    - name: post3
      kind: cylinder
      radius: 0.008
      length: 0.1609
      X_W:
        xyz: [0.13868, -0.01637, 0.41763]
        rpy_deg: [0.0, 0.0, 0.0]
    - name: roof
      kind: box
      size: [0.1117, 0.1938, 0.01]
      X_W:
        xyz: [0.2061, 0.1151, 0.50306]
        rpy_deg: [0.0, 0.0, 29.181]
    - name: bar0
      kind: box
      size: [0.012, 0.1638, 0.012]
      X_W:
        xyz: [0.24177, 0.13502, 0.42774]
        rpy_deg: [0.0, 0.0, 29.181]
    objects:
    - name: target
      kind: cylinder
      radius: 0.0231
      length: 0.0993
      mass: 0.1
      X_W: &id004
        xyz: [0.17026, 0.09508, 0.38685]
        rpy_deg: [0.0, 0.0, 72.362]
      place: *id004
      color: [0.85, 0.15, 0.15, 1.0]
    default_object: target
- id: cage_004
  index: 4
  seed: [20261214, 4, 4]
  target: target
  feasibility: infeasible
  reason: every pre-grasp configuration collides (or leaves the limits)
  q_start: [-0.018505267, 1.194211174, -2.712903135, 3.099738802, 1.995000442, 0.227069292]
  finger_open: 0.02905
  goals: []
  grasps: []
  witness: null
  stats: {grasp_poses: 148, poses_with_ik: 7, ik_candidates: 7, pre_free: 0}
  scene:
    name: cage_004
    description: 'cage: posts, a partial roof and bars around the target, open toward the arm'
    robot:
      X_WB:
        xyz: [0.0, 0.0, 1.0]
        rpy_deg: [0, 0, 0]
    tables:
    - name: table
      top_center: [0.28851, 0.08223, 0.35971]
      size: [0.5, 0.8]
      thickness: 0.03
    obstacles:
    - name: post0
      kind: cylinder
      radius: 0.008
      length: 0.1882
      X_W:
        xyz: [0.29644, 0.17829, 0.45381]
        rpy_deg: [0.0, 0.0, 0.0]
    - name: post1
      kind: cylinder
      radius: 0.008
      length: 0.1882
      X_W:
        xyz: [0.34589, 0.00479, 0.45381]
        rpy_deg: [0.0, 0.0, 0.0]
    - name: post2
      kind: cylinder
      radius: 0.008
      length: 0.1882
      X_W:
        xyz: [0.12294, 0.12884, 0.45381]
        rpy_deg: [0.0, 0.0, 0.0]
    - name: post3
      kind: cylinder
      radius: 0.008
      length: 0.1882
      X_W:
        xyz: [0.17239, -0.04466, 0.45381]
        rpy_deg: [0.0, 0.0, 0.0]
    - name: roof
      kind: box
      size: [0.0909, 0.2104, 0.01]
      X_W:
        xyz: [0.2919, 0.0832, 0.55292]
        rpy_deg: [0.0, 0.0, 15.908]
    - name: bar0
      kind: box
      size: [0.012, 0.1804, 0.012]
      X_W:
        xyz: [0.32117, 0.09154, 0.46641]
        rpy_deg: [0.0, 0.0, 15.908]
    - name: bar1
      kind: box
      size: [0.1804, 0.012, 0.012]
      X_W:
        xyz: [0.20969, 0.15356, 0.46641]
        rpy_deg: [0.0, 0.0, 15.908]
    - name: bar2
      kind: box
      size: [0.1804, 0.012, 0.012]
      X_W:
        xyz: [0.25914, -0.01994, 0.46641]
        rpy_deg: [0.0, 0.0, 15.908]
    objects:
    - name: target
      kind: box
      size: [0.052, 0.0381, 0.0812]
      mass: 0.1
      X_W: &id005
        xyz: [0.23442, 0.06681, 0.40031]
        rpy_deg: [0.0, 0.0, -4.888]
      place: *id005
      color: [0.85, 0.15, 0.15, 1.0]
    default_object: target
- id: cage_005
  index: 5
  seed: [20261214, 4, 5]
  target: target
  feasibility: feasible
  reason: 'pre-screen: RRTConnect: exact solution'
  q_start: [0.204902344, 1.007282355, -2.727048689, 2.954053451, 1.716317626, 0.026121395]
  finger_open: 0.029
  goals:
  - [-1.056161639, 0.024159069, -2.616402158, 3.247216351, 1.548407965, 0.063605783]
  grasps:
  - [-1.028751994, 0.033731949, -2.781102124, 3.224195543, 1.701672566, 0.036601684]
  witness:
  - [0.204902344, 1.007282355, -2.727048689, 2.954053451, 1.716317626, 0.026121395]
  - [-0.679082925, 1.149258636, -2.673209012, 2.486313767, 1.58406586, -0.074615121]
  - [-0.845931666, 0.951991332, -2.345272, 2.581163862, 1.582299187, -0.366808949]
  - [-1.056161639, 0.024159069, -2.616402158, 3.247216351, 1.548407965, 0.063605783]
  stats: {grasp_poses: 148, poses_with_ik: 7, ik_candidates: 4, pre_free: 1, grasp_free: 1, goals: 1, prescreen_s: 0.214, direct: false}
  scene:
    name: cage_005
    description: 'cage: posts, a partial roof and bars around the target, open toward the arm'
    robot:
      X_WB:
        xyz: [0.0, 0.0, 1.0]
        rpy_deg: [0, 0, 0]
    tables:
    - name: table
      top_center: [0.16403, -0.25119, 0.36333]
      size: [0.5, 0.8]
      thickness: 0.03
    obstacles:
    - name: post0
      kind: cylinder
      radius: 0.008
      length: 0.1593
      X_W:
        xyz: [0.25724, -0.23462, 0.44296]
        rpy_deg: [0.0, 0.0, 0.0]
    - name: post1
      kind: cylinder
      radius: 0.008
      length: 0.1593
      X_W:
        xyz: [0.11137, -0.32987, 0.44296]
        rpy_deg: [0.0, 0.0, 0.0]
    - name: post2
      kind: cylinder
      radius: 0.008
      length: 0.1593
      X_W:
        xyz: [0.16199, -0.08875, 0.44296]
        rpy_deg: [0.0, 0.0, 0.0]
    - name: post3
      kind: cylinder
      radius: 0.008
      length: 0.1593
      X_W:
        xyz: [0.01612, -0.184, 0.44296]
        rpy_deg: [0.0, 0.0, 0.0]
    - name: roof
      kind: box
      size: [0.1042, 0.2042, 0.01]
      X_W:
        xyz: [0.16402, -0.25117, 0.5276]
        rpy_deg: [0.0, 0.0, -56.856]
    - name: bar0
      kind: box
      size: [0.012, 0.1742, 0.012]
      X_W:
        xyz: [0.1843, -0.28224, 0.42171]
        rpy_deg: [0.0, 0.0, -56.856]
    - name: bar1
      kind: box
      size: [0.1742, 0.012, 0.012]
      X_W:
        xyz: [0.06374, -0.25693, 0.42171]
        rpy_deg: [0.0, 0.0, -56.856]
    objects:
    - name: target
      kind: box
      size: [0.038, 0.0491, 0.0835]
      mass: 0.1
      X_W: &id006
        xyz: [0.13668, -0.20931, 0.40508]
        rpy_deg: [0.0, 0.0, -53.523]
      place: *id006
      color: [0.85, 0.15, 0.15, 1.0]
    default_object: target
- id: cage_006
  index: 6
  seed: [20261214, 4, 6]
  target: target
  feasibility: infeasible
  reason: every pre-grasp configuration collides (or leaves the limits)
  q_start: [-0.014020901, 1.236698283, -2.391427852, 3.19385185, 1.734965094, 0.010261799]
  finger_open: 0.0278
  goals: []
  grasps: []
  witness: null
  stats: {grasp_poses: 132, poses_with_ik: 5, ik_candidates: 2, pre_free: 0}
  scene:
    name: cage_006
    description: 'cage: posts, a partial roof and bars around the target, open toward the arm'
    robot:
      X_WB:
        xyz: [0.0, 0.0, 1.0]
        rpy_deg: [0, 0, 0]
    tables:
    - name: table
      top_center: [0.16928, 0.24768, 0.35785]
      size: [0.5, 0.8]
      thickness: 0.03
    obstacles:
    - name: post0
      kind: cylinder
      radius: 0.008
      length: 0.1756
      X_W:
        xyz: [0.11621, 0.32532, 0.44565]
        rpy_deg: [0.0, 0.0, 0.0]
    - name: post1
      kind: cylinder
      radius: 0.008
      length: 0.1756
      X_W:
        xyz: [0.26089, 0.22643, 0.44565]
        rpy_deg: [0.0, 0.0, 0.0]
    - name: post2
      kind: cylinder
      radius: 0.008
      length: 0.1756
      X_W:
        xyz: [0.01732, 0.18063, 0.44565]
        rpy_deg: [0.0, 0.0, 0.0]
    - name: post3
      kind: cylinder
      radius: 0.008
      length: 0.1756
      X_W:
        xyz: [0.16201, 0.08175, 0.44565]
        rpy_deg: [0.0, 0.0, 0.0]
    - name: roof
      kind: box
      size: [0.1134, 0.2052, 0.01]
      X_W:
        xyz: [0.16501, 0.24143, 0.53845]
        rpy_deg: [0.0, 0.0, 55.648]
    - name: bar0
      kind: box
      size: [0.012, 0.1752, 0.012]
      X_W:
        xyz: [0.18855, 0.27587, 0.43146]
        rpy_deg: [0.0, 0.0, 55.648]
    objects:
    - name: target
      kind: box
      size: [0.0429, 0.0356, 0.105]
      mass: 0.1
      X_W: &id007
        xyz: [0.13911, 0.20353, 0.41035]
        rpy_deg: [0.0, 0.0, 59.28]
      place: *id007
      color: [0.85, 0.15, 0.15, 1.0]
    default_object: target
- id: cage_007
  index: 7
  seed: [20261214, 4, 7]
  target: target
  feasibility: infeasible
  reason: every pre-grasp configuration collides (or leaves the limits)
  q_start: [0.151117321, 1.116737956, -2.4450171, 3.031320983, 1.712029994, -0.059279389]
  finger_open: 0.0301
  goals: []
  grasps: []
  witness: null
  stats: {grasp_poses: 132, poses_with_ik: 13, ik_candidates: 5, pre_free: 0}
  scene:
    name: cage_007
    description: 'cage: posts, a partial roof and bars around the target, open toward the arm'
    robot:
      X_WB:
        xyz: [0.0, 0.0, 1.0]
        rpy_deg: [0, 0, 0]
    tables:
    - name: table
      top_center: [0.17369, 0.24461, 0.3441]
      size: [0.5, 0.8]
      thickness: 0.03
    obstacles:
    - name: post0
      kind: cylinder
      radius: 0.008
      length: 0.207
      X_W:
        xyz: [0.1124, 0.30005, 0.4476]
        rpy_deg: [0.0, 0.0, 0.0]
    - name: post1
      kind: cylinder
      radius: 0.008
      length: 0.207
      X_W:
        xyz: [0.24623, 0.20502, 0.4476]
        rpy_deg: [0.0, 0.0, 0.0]
    - name: post2
      kind: cylinder
      radius: 0.008
      length: 0.207
      X_W:
        xyz: [0.01737, 0.16622, 0.4476]
        rpy_deg: [0.0, 0.0, 0.0]
    - name: post3
      kind: cylinder
      radius: 0.008
      length: 0.207
      X_W:
        xyz: [0.1512, 0.07119, 0.4476]
        rpy_deg: [0.0, 0.0, 0.0]
    - name: roof
      kind: box
      size: [0.0869, 0.1941, 0.01]
      X_W:
        xyz: [0.16284, 0.22934, 0.55609]
        rpy_deg: [0.0, 0.0, 54.623]
    - name: bar0
      kind: box
      size: [0.012, 0.1641, 0.012]
      X_W:
        xyz: [0.17931, 0.25254, 0.45931]
        rpy_deg: [0.0, 0.0, 54.623]
    - name: bar1
      kind: box
      size: [0.1641, 0.012, 0.012]
      X_W:
        xyz: [0.06489, 0.23313, 0.45931]
        rpy_deg: [0.0, 0.0, 54.623]
    - name: bar2
      kind: box
      size: [0.1641, 0.012, 0.012]
      X_W:
        xyz: [0.19872, 0.13811, 0.45931]
        rpy_deg: [0.0, 0.0, 54.623]
    objects:
    - name: target
      kind: box
      size: [0.0402, 0.0558, 0.0989]
      mass: 0.1
      X_W: &id008
        xyz: [0.1318, 0.18562, 0.39355]
        rpy_deg: [0.0, 0.0, 10.906]
      place: *id008
      color: [0.85, 0.15, 0.15, 1.0]
    default_object: target
