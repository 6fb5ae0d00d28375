# Planning benchmark suite 'table_pick' (generated; do not edit by hand).
# Regenerate: python -m kejia_arm.planning.benchmark_suites --write --suite table_pick --problems 8 --seed 20261214
# Each problem's 'scene' is a scene mapping (planning/scene.py); angles in rad.
benchmark_suite: table_pick
format: 1
generator: {seed: 20261214, problems: 8, prescreen_timeout: 3.0, max_goals: 6, format: 1}
feasibility_counts: {feasible: 6, infeasible: 2, unknown: 0}
problems:
- id: table_pick_000
  index: 0
  seed: [20261214, 0, 0]
  target: target
  feasibility: feasible
  reason: 'pre-screen: RRTConnect: exact solution'
  q_start: [0.092700458, 0.942794082, -2.474495053, 3.198902418, 1.921374666, 0.248644526]
  finger_open: 0.0368
  goals:
  - [0.026566131, 0.211753206, -2.7562201, 4.112524884, 1.500818414, 0.501195869]
  - [-0.085598859, 0.135405828, -2.830899266, 4.441191789, 1.731931013, 0.444874167]
  - [1.206240222, 0.224517075, -2.747169572, 2.233972445, 1.452823172, -0.49306466]
  - [0.063355677, 0.143653367, -2.685513223, 4.081346835, 1.48239163, 0.491328634]
  - [1.343335558, 0.146750409, -2.816880901, 1.890564367, 1.702831053, -0.462711025]
  - [-0.053499237, 0.068159724, -2.759964382, 4.412317314, 1.717552758, 0.444491343]
  grasps:
  - [0.286083066, 0.195797796, -2.850926055, 3.875075648, 1.472461832, 0.329971281]
  - [0.168239612, 0.155040607, -2.904563597, 4.219966102, 1.656207436, 0.356057757]
  - [0.953753576, 0.201813612, -2.844474026, 2.470982902, 1.441824451, -0.312935554]
  - [0.310109389, 0.125251565, -2.782827581, 3.852805329, 1.466889165, 0.319894098]
  - [1.085043716, 0.161640066, -2.89444488, 2.11480004, 1.629064847, -0.359828743]
  - [0.195417539, 0.086210977, -2.83529678, 4.195228193, 1.646901934, 0.351400376]
  witness:
  - [0.092700458, 0.942794082, -2.474495053, 3.198902418, 1.921374666, 0.248644526]
  - [0.703444463, 0.581506464, -2.51740264, 3.874465375, 1.596579426, 0.162420513]
  - [0.026566131, 0.211753206, -2.7562201, 4.112524884, 1.500818414, 0.501195869]
  stats: {grasp_poses: 384, poses_with_ik: 50, ik_candidates: 34, pre_free: 19, grasp_free: 13, goals: 6, prescreen_s: 0.092, direct: false}
  scene:
    name: table_pick_000
    description: 'table pick: a table, the target and one or two other objects on it'
    robot:
      X_WB:
        xyz: [0.0, 0.0, 1.0]
        rpy_deg: [0, 0, 0]
    tables:
    - name: table
      top_center: [0.19839, 0.22504, 0.35255]
      size: [0.5, 0.8]
      thickness: 0.03
    obstacles:
    - name: object0
      kind: cylinder
      radius: 0.0215
      length: 0.1108
      X_W:
        xyz: [0.01048, 0.22394, 0.40796]
        rpy_deg: [0.0, 0.0, 0.0]
    - name: object1
      kind: box
      size: [0.0408, 0.0578, 0.0912]
      X_W:
        xyz: [0.31262, 0.04114, 0.39816]
        rpy_deg: [0.0, 0.0, 52.653]
    objects:
    - name: target
      kind: cylinder
      radius: 0.0268
      length: 0.0974
      mass: 0.1
      X_W: &id001
        xyz: [0.17746, 0.13032, 0.40125]
        rpy_deg: [0.0, 0.0, -41.124]
      place: *id001
      color: [0.85, 0.15, 0.15, 1.0]
    default_object: target
- id: table_pick_001
  index: 1
  seed: [20261214, 0, 1]
  target: target
  feasibility: feasible
  reason: 'pre-screen: RRTConnect: exact solution'
  q_start: [-0.022010919, 0.907389411, -2.520243816, 3.092587774, 2.001157133, 0.199946255]
  finger_open: 0.02845
  goals:
  - [0.039918233, 0.095026756, -2.906391515, 2.170959239, 1.651522662, -0.280703821]
  - [0.01835872, 0.028872676, -2.845616656, 2.190705579, 1.648919388, -0.272295068]
  grasps:
  - [-0.1332827, 0.10937323, -3.018529328, 2.327725524, 1.675294291, -0.174239306]
  - [-0.149914779, 0.043369707, -2.959195081, 2.343137033, 1.677185375, -0.166770376]
  witness:
  - [-0.022010919, 0.907389411, -2.520243816, 3.092587774, 2.001157133, 0.199946255]
  - [0.27681807, 0.367062194, -2.433378137, 3.081782771, 1.768865106, -0.17202974]
  - [0.039918233, 0.095026756, -2.906391515, 2.170959239, 1.651522662, -0.280703821]
  stats: {grasp_poses: 136, poses_with_ik: 6, ik_candidates: 5, pre_free: 2, grasp_free: 2, goals: 2, prescreen_s: 0.087, direct: false}
  scene:
    name: table_pick_001
    description: 'table pick: a table, the target and one or two other objects on it'
    robot:
      X_WB:
        xyz: [0.0, 0.0, 1.0]
        rpy_deg: [0, 0, 0]
    tables:
    - name: table
      top_center: [0.26088, -0.14813, 0.35502]
      size: [0.5, 0.8]
      thickness: 0.03
    obstacles:
    - name: object0
      kind: box
      size: [0.0325, 0.0446, 0.1167]
      X_W:
        xyz: [0.09096, -0.14971, 0.41339]
        rpy_deg: [0.0, 0.0, -87.776]
    - name: object1
      kind: cylinder
      radius: 0.0268
      length: 0.0648
      X_W:
        xyz: [0.17162, -0.24907, 0.38743]
        rpy_deg: [0.0, 0.0, 0.0]
    objects:
    - name: target
      kind: box
      size: [0.0456, 0.0369, 0.0929]
      mass: 0.1
      X_W: &id002
        xyz: [0.24744, -0.11199, 0.40147]
        rpy_deg: [0.0, 0.0, -56.096]
      place: *id002
      color: [0.85, 0.15, 0.15, 1.0]
    default_object: target
- id: table_pick_002
  index: 2
  seed: [20261214, 0, 2]
  target: target
  feasibility: feasible
  reason: 'pre-screen: RRTConnect: exact solution'
  q_start: [-0.108428238, 1.123052829, -2.612683975, 2.94261883, 1.99861158, -0.143948879]
  finger_open: 0.02935
  goals:
  - [0.081495324, 0.07491161, -2.570396434, 2.672765234, 1.524997455, -0.319541464]
  - [0.049209974, 0.015659477, -2.535468791, 2.699869971, 1.538433849, -0.291650355]
  grasps:
  - [-0.058263789, 0.07538775, -2.717765016, 2.789784471, 1.629323091, -0.191663054]
  - [-0.077202102, 0.019327029, -2.685660137, 2.80539639, 1.648884538, -0.175198676]
  witness:
  - [-0.108428238, 1.123052829, -2.612683975, 2.94261883, 1.99861158, -0.143948879]
  - [0.261269741, 0.424571486, -2.449440828, 2.975339818, 1.597017636, -0.267358551]
  - [0.081495324, 0.07491161, -2.570396434, 2.672765234, 1.524997455, -0.319541464]
  stats: {grasp_poses: 148, poses_with_ik: 8, ik_candidates: 8, pre_free: 2, grasp_free: 2, goals: 2, prescreen_s: 0.069, direct: false}
  scene:
    name: table_pick_002
    description: 'table pick: a table, the target and one or two other objects on it'
    robot:
      X_WB:
        xyz: [0.0, 0.0, 1.0]
        rpy_deg: [0, 0, 0]
    tables:
    - name: table
      top_center: [0.29731, -0.04008, 0.36399]
      size: [0.5, 0.8]
      thickness: 0.03
    obstacles:
    - name: object0
      kind: cylinder
      radius: 0.0252
      length: 0.0771
      X_W:
        xyz: [0.31333, 0.06495, 0.40254]
        rpy_deg: [0.0, 0.0, 0.0]
    objects:
    - name: target
      kind: box
      size: [0.0412, 0.0387, 0.0837]
      mass: 0.1
      X_W: &id003
        xyz: [0.21576, -0.05107, 0.40584]
        rpy_deg: [0.0, 0.0, 63.257]
      place: *id003
      color: [0.85, 0.15, 0.15, 1.0]
    default_object: target
- id: table_pick_003
  index: 3
  seed: [20261214, 0, 3]
  target: target
  feasibility: feasible
  reason: 'pre-screen: direct joint-space segment'
  q_start: [0.124846698, 1.281308637, -2.456070013, 3.253260782, 1.685272307, 0.013970925]
  finger_open: 0.0359
  goals:
  - [-1.390518285, 0.161530155, -2.642988027, 3.525630669, 1.486465021, 0.268512959]
  - [-1.365622403, 0.111070793, -2.609905471, 3.50421781, 1.497138611, 0.248056587]
  grasps:
  - [-1.271327797, 0.157058221, -2.791897638, 3.423284824, 1.609857611, 0.156424544]
  - [-1.257385187, 0.108891469, -2.761077188, 3.411553793, 1.624733941, 0.145279373]
  witness:
  - [0.124846698, 1.281308637, -2.456070013, 3.253260782, 1.685272307, 0.013970925]
  - [-1.390518285, 0.161530155, -2.642988027, 3.525630669, 1.486465021, 0.268512959]
  stats: {grasp_poses: 148, poses_with_ik: 10, ik_candidates: 8, pre_free: 3, grasp_free: 3, goals: 2, prescreen_s: 0.073, direct: true}
  scene:
    name: table_pick_003
    description: 'table pick: a table, the target and one or two other objects on it'
    robot:
      X_WB:
        xyz: [0.0, 0.0, 1.0]
        rpy_deg: [0, 0, 0]
    tables:
    - name: table
      top_center: [0.20959, -0.21465, 0.3358]
      size: [0.5, 0.8]
      thickness: 0.03
    obstacles:
    - name: object0
      kind: box
      size: [0.0543, 0.0531, 0.0725]
      X_W:
        xyz: [0.24723, -0.13914, 0.37202]
        rpy_deg: [0.0, 0.0, -47.52]
    - name: object1
      kind: cylinder
      radius: 0.0223
      length: 0.096
      X_W:
        xyz: [0.28986, -0.00553, 0.38381]
        rpy_deg: [0.0, 0.0, 0.0]
    objects:
    - name: target
      kind: box
      size: [0.0518, 0.0544, 0.0766]
      mass: 0.1
      X_W: &id004
        xyz: [0.09293, -0.19729, 0.3741]
        rpy_deg: [0.0, 0.0, 35.866]
      place: *id004
      color: [0.85, 0.15, 0.15, 1.0]
    default_object: target
- id: table_pick_004
  index: 4
  seed: [20261214, 0, 4]
  target: target
  feasibility: infeasible
  reason: every grasp configuration collides
  q_start: [0.03252358, 0.954877126, -2.499452075, 3.168722859, 1.878677791, 0.097390236]
  finger_open: 0.0283
  goals: []
  grasps: []
  witness: null
  stats: {grasp_poses: 132, poses_with_ik: 12, ik_candidates: 2, pre_free: 2, grasp_free: 0, goals: 0}
  scene:
    name: table_pick_004
    description: 'table pick: a table, the target and one or two other objects on it'
    robot:
      X_WB:
        xyz: [0.0, 0.0, 1.0]
        rpy_deg: [0, 0, 0]
    tables:
    - name: table
      top_center: [0.29792, 0.03529, 0.35827]
      size: [0.5, 0.8]
      thickness: 0.03
    obstacles:
    - name: object0
      kind: box
      size: [0.0471, 0.0351, 0.0621]
      X_W:
        xyz: [0.17045, 0.1467, 0.38933]
        rpy_deg: [0.0, 0.0, -66.955]
    - name: object1
      kind: box
      size: [0.051, 0.0342, 0.08]
      X_W:
        xyz: [0.27088, 0.0476, 0.39828]
        rpy_deg: [0.0, 0.0, 86.018]
    objects:
    - name: target
      kind: box
      size: [0.0366, 0.0527, 0.0998]
      mass: 0.1
      X_W: &id005
        xyz: [0.19863, -0.0273, 0.40817]
        rpy_deg: [0.0, 0.0, -43.547]
      place: *id005
      color: [0.85, 0.15, 0.15, 1.0]
    default_object: target
- id: table_pick_005
  index: 5
  seed: [20261214, 0, 5]
  target: target
  feasibility: feasible
  reason: 'pre-screen: RRTConnect: exact solution'
  q_start: [0.038600076, 1.158583763, -2.788526748, 3.37210974, 1.705518145, -0.243354346]
  finger_open: 0.03255
  goals:
  - [0.979517345, 0.169698328, -2.877146887, 1.823088185, 1.742902164, -0.435304589]
  - [-0.458000957, 0.132063545, -2.939493988, 4.64704521, 1.825579494, 0.345665618]
  - [0.947180129, 0.102415212, -2.803330645, 1.852827537, 1.727966156, -0.438025896]
  - [-0.429956536, 0.0646963, -2.864922507, 4.618940527, 1.815744329, 0.352315916]
  - [0.920986373, 0.03269997, -2.731800105, 1.876279247, 1.716725866, -0.436504567]
  grasps:
  - [0.726007402, 0.190933322, -2.950070695, 2.04472562, 1.667185366, -0.350939466]
  - [-0.227923046, 0.167344459, -2.995281288, 4.436111678, 1.757015901, 0.312363827]
  - [0.698331364, 0.121910232, -2.877713904, 2.070211304, 1.656459345, -0.349027458]
  - [-0.201207632, 0.09895415, -2.921604427, 4.410226462, 1.747543751, 0.315105438]
  - [0.67618368, 0.051109287, -2.807454147, 2.090360161, 1.649452755, -0.344477741]
  witness:
  - [0.038600076, 1.158583763, -2.788526748, 3.37210974, 1.705518145, -0.243354346]
  - [1.205431964, 0.394926748, -2.360882165, 2.609162351, 1.468872289, -0.319587722]
  - [0.979517345, 0.169698328, -2.877146887, 1.823088185, 1.742902164, -0.435304589]
  stats: {grasp_poses: 128, poses_with_ik: 13, ik_candidates: 8, pre_free: 8, grasp_free: 5, goals: 5, prescreen_s: 0.094, direct: false}
  scene:
    name: table_pick_005
    description: 'table pick: a table, the target and one or two other objects on it'
    robot:
      X_WB:
        xyz: [0.0, 0.0, 1.0]
        rpy_deg: [0, 0, 0]
    tables:
    - name: table
      top_center: [0.28718, 0.08676, 0.34327]
      size: [0.5, 0.8]
      thickness: 0.03
    obstacles:
    - name: object0
      kind: cylinder
      radius: 0.0198
      length: 0.0846
      X_W:
        xyz: [0.24404, -0.04932, 0.38557]
        rpy_deg: [0.0, 0.0, 0.0]
    objects:
    - name: target
      kind: box
      size: [0.0451, 0.0456, 0.0984]
      mass: 0.1
      X_W: &id006
        xyz: [0.20909, 0.05682, 0.39247]
        rpy_deg: [0.0, 0.0, 65.121]
      place: *id006
      color: [0.85, 0.15, 0.15, 1.0]
    default_object: target
- id: table_pick_006
  index: 6
  seed: [20261214, 0, 6]
  target: target
  feasibility: infeasible
  reason: every pre-grasp configuration collides (or leaves the limits)
  q_start: [-0.210519388, 1.269797399, -2.671765371, 3.368625292, 1.888355624, 0.170548164]
  finger_open: 0.03215
  goals: []
  grasps: []
  witness: null
  stats: {grasp_poses: 160, poses_with_ik: 9, ik_candidates: 6, pre_free: 0}
  scene:
    name: table_pick_006
    description: 'table pick: a table, the target and one or two other objects on it'
    robot:
      X_WB:
        xyz: [0.0, 0.0, 1.0]
        rpy_deg: [0, 0, 0]
    tables:
    - name: table
      top_center: [0.23692, 0.18403, 0.35134]
      size: [0.5, 0.8]
      thickness: 0.03
    obstacles:
    - name: object0
      kind: box
      size: [0.0448, 0.0323, 0.1064]
      X_W:
        xyz: [0.27273, 0.03272, 0.40456]
        rpy_deg: [0.0, 0.0, -83.129]
    - name: object1
      kind: box
      size: [0.0324, 0.0578, 0.0895]
      X_W:
        xyz: [0.10987, 0.10838, 0.39611]
        rpy_deg: [0.0, 0.0, 6.326]
    objects:
    - name: target
      kind: box
      size: [0.0443, 0.0541, 0.0719]
      mass: 0.1
      X_W: &id007
        xyz: [0.22462, 0.13012, 0.38729]
        rpy_deg: [0.0, 0.0, -5.857]
      place: *id007
      color: [0.85, 0.15, 0.15, 1.0]
    default_object: target
- id: table_pick_007
  index: 7
  seed: [20261214, 0, 7]
  target: target
  feasibility: feasible
  reason: 'pre-screen: direct joint-space segment'
  q_start: [-0.081971675, 1.265077532, -2.424010247, 3.036666236, 1.734955355, 0.023524584]
  finger_open: 0.0368
  goals:
  - [0.483166284, 0.114773536, -2.77346218, 1.72979612, 1.783489208, -0.494588794]
  - [0.45040756, 0.051938857, -2.705829455, 1.759205794, 1.76760935, -0.496717499]
  - [-0.839140089, 0.021424849, -2.459857788, 3.84183047, 1.578060844, 0.501967001]
  - [-1.114823024, 0.014464135, -2.755550908, 4.67007471, 1.837740838, 0.415094672]
  grasps:
  - [0.202321473, 0.140644172, -2.83443714, 1.970350098, 1.672201984, -0.42569086]
  - [0.1730282, 0.076015206, -2.768411884, 1.996382011, 1.660006346, -0.421859622]
  - [-0.611821462, 0.023997297, -2.592502807, 3.66256923, 1.60651673, 0.316911013]
  - [-0.863101267, 0.05160693, -2.803845744, 4.443346706, 1.743989023, 0.388546938]
  witness:
  - [-0.081971675, 1.265077532, -2.424010247, 3.036666236, 1.734955355, 0.023524584]
  - [-0.839140089, 0.021424849, -2.459857788, 3.84183047, 1.578060844, 0.501967001]
  stats: {grasp_poses: 384, poses_with_ik: 45, ik_candidates: 14, pre_free: 7, grasp_free: 4, goals: 4, prescreen_s: 0.04, direct: true}
  scene:
    name: table_pick_007
    description: 'table pick: a table, the target and one or two other objects on it'
    robot:
      X_WB:
        xyz: [0.0, 0.0, 1.0]
        rpy_deg: [0, 0, 0]
    tables:
    - name: table
      top_center: [0.26528, -0.1401, 0.36387]
      size: [0.5, 0.8]
      thickness: 0.03
    obstacles:
    - name: object0
      kind: box
      size: [0.0448, 0.0567, 0.1128]
      X_W:
        xyz: [0.09215, -0.20566, 0.42028]
        rpy_deg: [0.0, 0.0, 58.128]
    - name: object1
      kind: box
      size: [0.0352, 0.0551, 0.0703]
      X_W:
        xyz: [0.29472, -0.06689, 0.39902]
        rpy_deg: [0.0, 0.0, -58.125]
    objects:
    - name: target
      kind: cylinder
      radius: 0.0268
      length: 0.0935
      mass: 0.1
      X_W: &id008
        xyz: [0.19053, -0.06569, 0.41062]
        rpy_deg: [0.0, 0.0, 42.087]
      place: *id008
      color: [0.85, 0.15, 0.15, 1.0]
    default_object: target
