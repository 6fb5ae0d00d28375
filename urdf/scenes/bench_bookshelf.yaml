# Planning benchmark suite 'bookshelf' (generated; do not edit by hand).
# Regenerate: python -m kejia_arm.planning.benchmark_suites --write --suite bookshelf --problems 8 --seed 20261214
# Each problem's 'scene' is a scene mapping (planning/scene.py); angles in rad.
benchmark_suite: bookshelf
format: 1
generator: {seed: 20261214, problems: 8, prescreen_timeout: 3.0, max_goals: 6, format: 1}
feasibility_counts: {feasible: 5, infeasible: 3, unknown: 0}
problems:
- id: bookshelf_000
  index: 0
  seed: [20261214, 3, 0]
  target: target
  feasibility: feasible
  reason: 'pre-screen: RRTConnect: exact solution'
  q_start: [-0.176358625, 1.212425987, -2.725438338, 2.918130367, 1.87191526, -0.165992409]
  finger_open: 0.0325
  goals:
  - [0.157402329, 0.068842332, -2.72424135, 4.67914891, 1.850280431, 0.50462598]
  - [0.184758185, 0.016374261, -2.667750388, 4.654027924, 1.837278976, 0.508188758]
  grasps:
  - [0.447838452, 0.105409435, -2.771586349, 4.428159805, 1.719685994, 0.472195215]
  - [0.474339599, 0.051625674, -2.716297834, 4.404908813, 1.707627825, 0.470071232]
  witness:
  - [-0.176358625, 1.212425987, -2.725438338, 2.918130367, 1.87191526, -0.165992409]
  - [0.090814836, 0.248935846, -2.464973346, 4.283142909, 1.762425387, 0.497862648]
  - [0.157402329, 0.068842332, -2.72424135, 4.67914891, 1.850280431, 0.50462598]
  stats: {grasp_poses: 432, poses_with_ik: 38, ik_candidates: 5, pre_free: 2, grasp_free: 2, goals: 2, prescreen_s: 0.045, direct: false}
  scene:
    name: bookshelf_000
    description: 'bookshelf: a shelf compartment turned toward the arm, the target on its bottom board'
    robot:
      X_WB:
        xyz: [0.0, 0.0, 1.0]
        rpy_deg: [0, 0, 0]
    shelves:
    - name: shelf
      X_W:
        xyz: [0.08986, 0.06477, 0.38279]
        rpy_deg: [0.0, 0.0, 35.783]
      inner_size: [0.2406, 0.4155, 0.365]
      thickness: 0.02
    obstacles:
    - name: neighbour
      kind: cylinder
      radius: 0.0186
      length: 0.0854
      X_W:
        xyz: [0.03575, 0.23868, 0.42548]
        rpy_deg: [0.0, 0.0, 0.0]
    objects:
    - name: target
      kind: cylinder
      radius: 0.0225
      length: 0.0822
      mass: 0.1
      X_W: &id001
        xyz: [0.09436, 0.15735, 0.42389]
        rpy_deg: [0.0, 0.0, 29.716]
      place: *id001
      color: [0.85, 0.15, 0.15, 1.0]
    default_object: target
- id: bookshelf_001
  index: 1
  seed: [20261214, 3, 1]
  target: target
  feasibility: feasible
  reason: 'pre-screen: RRTConnect: exact solution'
  q_start: [0.08651169, 1.130426895, -2.440780384, 3.004349793, 1.827842422, 0.157736757]
  finger_open: 0.0284
  goals:
  - [0.988433743, 0.151158172, -2.720757946, 2.199672558, 1.500785832, -0.470343662]
  grasps:
  - [0.750538689, 0.136699894, -2.819399969, 2.419498585, 1.489845654, -0.307946923]
  witness:
  - [0.08651169, 1.130426895, -2.440780384, 3.004349793, 1.827842422, 0.157736757]
  - [0.506307079, 0.83161102, -2.487865041, 2.643855754, 1.735315543, -0.020938046]
  - [0.988433743, 0.151158172, -2.720757946, 2.199672558, 1.500785832, -0.470343662]
  stats: {grasp_poses: 408, poses_with_ik: 46, ik_candidates: 34, pre_free: 3, grasp_free: 1, goals: 1, prescreen_s: 0.046, direct: false}
  scene:
    name: bookshelf_001
    description: 'bookshelf: a shelf compartment turned toward the arm, the target on its bottom board'
    robot:
      X_WB:
        xyz: [0.0, 0.0, 1.0]
        rpy_deg: [0, 0, 0]
    shelves:
    - name: shelf
      X_W:
        xyz: [0.09688, 0.08816, 0.36416]
        rpy_deg: [0.0, 0.0, 42.303]
      inner_size: [0.2038, 0.4294, 0.3519]
      thickness: 0.02
    obstacles:
    - name: neighbour
      kind: box
      size: [0.0442, 0.0537, 0.0606]
      X_W:
        xyz: [0.28803, -0.00179, 0.39444]
        rpy_deg: [0.0, 0.0, 30.241]
    objects:
    - name: target
      kind: cylinder
      radius: 0.0184
      length: 0.101
      mass: 0.1
      X_W: &id002
        xyz: [0.20141, 0.09339, 0.41466]
        rpy_deg: [0.0, 0.0, 7.017]
      place: *id002
      color: [0.85, 0.15, 0.15, 1.0]
    default_object: target
- id: bookshelf_002
  index: 2
  seed: [20261214, 3, 2]
  target: target
  feasibility: infeasible
  reason: no grasp pose of the target has an in-limit IK solution
  q_start: [-0.070322675, 1.071885786, -2.858846674, 3.295322845, 1.84589388, 0.097045926]
  finger_open: 0.04
  goals: []
  grasps: []
  witness: null
  stats: {grasp_poses: 148, poses_with_ik: 7, ik_candidates: 0}
  scene:
    name: bookshelf_002
    description: 'bookshelf: a shelf compartment turned toward the arm, the target on its bottom board'
    robot:
      X_WB:
        xyz: [0.0, 0.0, 1.0]
        rpy_deg: [0, 0, 0]
    shelves:
    - name: shelf
      X_W:
        xyz: [0.1228, 0.03811, 0.38136]
        rpy_deg: [0.0, 0.0, 17.242]
      inner_size: [0.2545, 0.3735, 0.3809]
      thickness: 0.02
    obstacles:
    - name: neighbour
      kind: cylinder
      radius: 0.0183
      length: 0.1343
      X_W:
        xyz: [0.19295, -0.01843, 0.4485]
        rpy_deg: [0.0, 0.0, 0.0]
    objects:
    - name: target
      kind: box
      size: [0.0391, 0.0527, 0.0838]
      mass: 0.1
      X_W: &id003
        xyz: [0.16593, 0.06863, 0.42326]
        rpy_deg: [0.0, 0.0, -50.747]
      place: *id003
      color: [0.85, 0.15, 0.15, 1.0]
    default_object: target
- id: bookshelf_003
  index: 3
  seed: [20261214, 3, 3]
  target: target
  feasibility: feasible
  reason: 'pre-screen: RRTConnect: exact solution'
  q_start: [0.19116224, 1.05264593, -2.7562943, 3.171297196, 1.848646806, 0.156544846]
  finger_open: 0.0281
  goals:
  - [-0.540084924, 0.096188278, -2.710909107, 3.915221591, 1.456534845, 0.372280693]
  - [-0.737352446, 0.136756698, -3.03923951, 4.665708189, 1.559421413, 0.238844296]
  - [-0.737352446, 0.077376621, -2.973323831, 4.665783448, 1.559116681, 0.245373223]
  - [-0.679909589, 0.037664255, -2.783665733, 4.276583828, 1.676161368, 0.3700458]
  - [-0.526558707, 0.036446768, -2.654195161, 3.902708916, 1.4540043, 0.365249535]
  - [-0.737352446, 0.017416852, -2.910434668, 4.665817826, 1.558980255, 0.248299641]
  grasps:
  - [-0.357045737, 0.079681512, -2.824307759, 3.737831684, 1.505250032, 0.226697063]
  - [-0.530488166, 0.131269368, -3.057913169, 4.463102482, 1.516985634, 0.208205161]
  - [-0.530488166, 0.071691159, -2.992153855, 4.463429714, 1.515461653, 0.214204379]
  - [-0.467687444, 0.0523808, -2.874746986, 4.087113579, 1.650621197, 0.266578137]
  - [-0.348226255, 0.019561644, -2.769272501, 3.729325105, 1.507578222, 0.221035695]
  - [-0.530488166, 0.011595743, -2.929493785, 4.463568184, 1.514829906, 0.216693861]
  witness:
  - [0.19116224, 1.05264593, -2.7562943, 3.171297196, 1.848646806, 0.156544846]
  - [-0.024145224, 0.737601815, -2.538461029, 3.066917014, 1.788572235, 0.099746436]
  - [0.015590547, 0.070373368, -2.496662319, 3.109549641, 1.641033138, 0.182018652]
  - [-0.540084924, 0.096188278, -2.710909107, 3.915221591, 1.456534845, 0.372280693]
  stats: {grasp_poses: 456, poses_with_ik: 37, ik_candidates: 28, pre_free: 9, grasp_free: 6, goals: 6, prescreen_s: 0.128, direct: false}
  scene:
    name: bookshelf_003
    description: 'bookshelf: a shelf compartment turned toward the arm, the target on its bottom board'
    robot:
      X_WB:
        xyz: [0.0, 0.0, 1.0]
        rpy_deg: [0, 0, 0]
    shelves:
    - name: shelf
      X_W:
        xyz: [0.1249, -0.04465, 0.38073]
        rpy_deg: [0.0, 0.0, -19.67]
      inner_size: [0.243, 0.3613, 0.3714]
      thickness: 0.02
    obstacles:
    - name: neighbour
      kind: box
      size: [0.0344, 0.0473, 0.1381]
      X_W:
        xyz: [0.28015, 0.0888, 0.44977]
        rpy_deg: [0.0, 0.0, -9.007]
    objects:
    - name: target
      kind: cylinder
      radius: 0.0181
      length: 0.0846
      mass: 0.1
      X_W: &id004
        xyz: [0.2385, -0.02771, 0.42303]
        rpy_deg: [0.0, 0.0, -76.848]
      place: *id004
      color: [0.85, 0.15, 0.15, 1.0]
    default_object: target
- id: bookshelf_004
  index: 4
  seed: [20261214, 3, 4]
  target: target
  feasibility: feasible
  reason: 'pre-screen: direct joint-space segment'
  q_start: [0.15463257, 0.858694267, -2.542013213, 3.306109665, 1.947737539, -0.242137072]
  finger_open: 0.0285
  goals:
  - [1.282944298, 0.21500265, -2.968337405, 1.594910651, 1.560934364, -0.388138984]
  - [1.282944298, 0.145839379, -2.885730495, 1.59477593, 1.560611111, -0.401579412]
  - [0.151570401, 0.079277606, -2.499774075, 3.682319393, 1.485531462, 0.403264489]
  - [0.980942908, 0.068769151, -2.505285497, 2.533896182, 1.529287082, -0.441495993]
  - [1.279779057, 0.072455829, -2.803704706, 1.703744564, 1.798843702, -0.42174436]
  - [1.193620226, 0.076518034, -2.652642714, 2.025526692, 1.598717465, -0.521685585]
  grasps:
  - [1.023487082, 0.205686082, -2.983843537, 1.838564011, 1.47050651, -0.349916078]
  - [1.023487082, 0.136046999, -2.901507339, 1.837310901, 1.467154745, -0.362226758]
  - [0.332617669, 0.069834469, -2.638834969, 3.530155237, 1.569104221, 0.23930321]
  - [0.782448756, 0.065455141, -2.642571057, 2.696114392, 1.591320255, -0.26942304]
  - [1.028970342, 0.102845782, -2.86297993, 1.92579712, 1.712098081, -0.369742534]
  - [0.923130073, 0.074093694, -2.738229578, 2.261379798, 1.532866522, -0.37549134]
  witness:
  - [0.15463257, 0.858694267, -2.542013213, 3.306109665, 1.947737539, -0.242137072]
  - [0.151570401, 0.079277606, -2.499774075, 3.682319393, 1.485531462, 0.403264489]
  stats: {grasp_poses: 408, poses_with_ik: 53, ik_candidates: 30, pre_free: 7, grasp_free: 7, goals: 6, prescreen_s: 0.021, direct: true}
  scene:
    name: bookshelf_004
    description: 'bookshelf: a shelf compartment turned toward the arm, the target on its bottom board'
    robot:
      X_WB:
        xyz: [0.0, 0.0, 1.0]
        rpy_deg: [0, 0, 0]
    shelves:
    - name: shelf
      X_W:
        xyz: [0.10329, 0.08917, 0.36667]
        rpy_deg: [0.0, 0.0, 40.802]
      inner_size: [0.2011, 0.4059, 0.3703]
      thickness: 0.02
    obstacles:
    - name: neighbour
      kind: box
      size: [0.0328, 0.043, 0.1197]
      X_W:
        xyz: [0.26723, 0.00351, 0.4265]
        rpy_deg: [0.0, 0.0, 17.778]
    objects:
    - name: target
      kind: cylinder
      radius: 0.0185
      length: 0.0972
      mass: 0.1
      X_W: &id005
        xyz: [0.1777, 0.10721, 0.41527]
        rpy_deg: [0.0, 0.0, 21.172]
      place: *id005
      color: [0.85, 0.15, 0.15, 1.0]
    default_object: target
- id: bookshelf_005
  index: 5
  seed: [20261214, 3, 5]
  target: target
  feasibility: infeasible
  reason: every pre-grasp configuration collides (or leaves the limits)
  q_start: [0.104189726, 1.237265627, -2.5200302, 3.045820558, 1.79206998, -0.214948694]
  finger_open: 0.0351
  goals: []
  grasps: []
  witness: null
  stats: {grasp_poses: 384, poses_with_ik: 8, ik_candidates: 2, pre_free: 0}
  scene:
    name: bookshelf_005
    description: 'bookshelf: a shelf compartment turned toward the arm, the target on its bottom board'
    robot:
      X_WB:
        xyz: [0.0, 0.0, 1.0]
        rpy_deg: [0, 0, 0]
    shelves:
    - name: shelf
      X_W:
        xyz: [0.08097, 0.0671, 0.37532]
        rpy_deg: [0.0, 0.0, 39.649]
      inner_size: [0.2017, 0.4327, 0.3728]
      thickness: 0.02
    obstacles:
    - name: neighbour
      kind: box
      size: [0.0428, 0.036, 0.1028]
      X_W:
        xyz: [0.13941, 0.06044, 0.42673]
        rpy_deg: [0.0, 0.0, -88.903]
    objects:
    - name: target
      kind: cylinder
      radius: 0.0251
      length: 0.1062
      mass: 0.1
      X_W: &id006
        xyz: [0.06833, 0.14622, 0.42842]
        rpy_deg: [0.0, 0.0, 16.269]
      place: *id006
      color: [0.85, 0.15, 0.15, 1.0]
    default_object: target
- id: bookshelf_006
  index: 6
  seed: [20261214, 3, 6]
  target: target
  feasibility: feasible
  reason: 'pre-screen: RRTConnect: exact solution'
  q_start: [-0.029204133, 0.94071227, -2.760024264, 3.145362061, 2.006752224, -0.089500497]
  finger_open: 0.0349
  goals:
  - [0.205456759, 0.16157201, -2.90129182, 1.622658533, 1.548768198, -0.401301479]
  - [0.205456759, 0.104609481, -2.836102761, 1.622475781, 1.548342491, -0.409519019]
  - [0.231025479, 0.012638181, -2.737524464, 1.706608526, 1.797371624, -0.428130086]
  - [0.205456759, 0.046651756, -2.77336557, 1.622368, 1.548095858, -0.414293335]
  - [-0.104114628, 0.010984992, -2.440853915, 2.563504475, 1.510011357, -0.424760409]
  grasps:
  - [-0.052758767, 0.150044016, -2.9199562, 1.865135558, 1.458191431, -0.354970489]
  - [-0.052758767, 0.092651762, -2.855097544, 1.864319612, 1.456028277, -0.362163103]
  - [-0.020990671, 0.043325702, -2.795588782, 1.929342134, 1.708375641, -0.376823849]
  - [-0.052758767, 0.034308956, -2.792768044, 1.863877444, 1.454875663, -0.366005072]
  - [-0.293839109, 0.004801393, -2.579216229, 2.720462707, 1.582320861, -0.256401332]
  witness:
  - [-0.029204133, 0.94071227, -2.760024264, 3.145362061, 2.006752224, -0.089500497]
  - [0.020060861, 0.798256947, -2.537357842, 2.818073119, 1.770680533, -0.138224976]
  - [0.11982055, 0.137868562, -2.453068948, 2.548670189, 1.457163477, -0.402609751]
  - [0.205456759, 0.16157201, -2.90129182, 1.622658533, 1.548768198, -0.401301479]
  stats: {grasp_poses: 432, poses_with_ik: 42, ik_candidates: 27, pre_free: 5, grasp_free: 5, goals: 5, prescreen_s: 0.373, direct: false}
  scene:
    name: bookshelf_006
    description: 'bookshelf: a shelf compartment turned toward the arm, the target on its bottom board'
    robot:
      X_WB:
        xyz: [0.0, 0.0, 1.0]
        rpy_deg: [0, 0, 0]
    shelves:
    - name: shelf
      X_W:
        xyz: [0.11638, -0.03169, 0.38785]
        rpy_deg: [0.0, 0.0, -15.233]
      inner_size: [0.244, 0.4139, 0.388]
      thickness: 0.02
    obstacles:
    - name: neighbour
      kind: box
      size: [0.0365, 0.0508, 0.0909]
      X_W:
        xyz: [0.15834, -0.19195, 0.43332]
        rpy_deg: [0.0, 0.0, -6.321]
    objects:
    - name: target
      kind: cylinder
      radius: 0.0249
      length: 0.0837
      mass: 0.1
      X_W: &id007
        xyz: [0.18206, -0.10484, 0.4297]
        rpy_deg: [0.0, 0.0, -83.349]
      place: *id007
      color: [0.85, 0.15, 0.15, 1.0]
    default_object: target
- id: bookshelf_007
  index: 7
  seed: [20261214, 3, 7]
  target: target
  feasibility: infeasible
  reason: no grasp pose of the target has an in-limit IK solution
  q_start: [-0.229795433, 0.991489484, -2.593859797, 3.021400004, 2.030312348, -0.004034935]
  finger_open: 0.04
  goals: []
  grasps: []
  witness: null
  stats: {grasp_poses: 160, poses_with_ik: 12, ik_candidates: 0}
  scene:
    name: bookshelf_007
    description: 'bookshelf: a shelf compartment turned toward the arm, the target on its bottom board'
    robot:
      X_WB:
        xyz: [0.0, 0.0, 1.0]
        rpy_deg: [0, 0, 0]
    shelves:
    - name: shelf
      X_W:
        xyz: [0.09926, -0.09726, 0.38245]
        rpy_deg: [0.0, 0.0, -44.416]
      inner_size: [0.2222, 0.4362, 0.3764]
      thickness: 0.02
    obstacles:
    - name: neighbour
      kind: cylinder
      radius: 0.0186
      length: 0.1096
      X_W:
        xyz: [0.21247, -0.08126, 0.43724]
        rpy_deg: [0.0, 0.0, 0.0]
    objects:
    - name: target
      kind: box
      size: [0.044, 0.0555, 0.0732]
      mass: 0.1
      X_W: &id008
        xyz: [0.12991, -0.16552, 0.41905]
        rpy_deg: [0.0, 0.0, 67.33]
      place: *id008
      color: [0.85, 0.15, 0.15, 1.0]
    default_object: target
