# The embedded default profile: honest and small enough for a 2-core CPU.
# The paper's sizes are in params/paper.yaml (see README, "Profiles").
base:
  seed: 0
  threads: 2
  categories: [mug, bowl, bottle]   # names from the registry below
categories:                 # the category registry (fgcore/categories.py; README "Add a category")
  mug:
    generator: mug          # procedural generator (augment.source: procedural); "" = none
    mesh_folder: ""         # a folder of mesh files: the category's shapes come from it instead
    up_axis: z              # up in its ACRONYM / mesh-folder meshes (ShapeNet is y up); auto = found per mesh
    open_top: true          # opens upwards (up_axis auto: the deepest opening is up; false: symmetry axis, narrow end up)
    front: handle           # handle: detect the handle, turn it to +x | none
    symmetric: false        # rotation about up ambiguous (pose loss by the up axis only)
    size: [0.08, 0.13]      # m, of size_measure
    size_measure: height    # height | diameter
    width: []               # m, body diameter [min, max] of the generator (mug, bottle); [] = its own (mug 0.064-0.092)
    variants: taper_stretch # TransGrasp augmentation: taper_stretch (x9) | stretch (x5) | none
    shapenet_synset: "03797390"
    acronym_prefix: Mug
    acronym_source: ../shared/data/acronym/grasps/Mug_62634df2ad8f19b87d1b7935311a2ed0_0.02328042176991366.h5   # annotate_source.mode acronym
    overrides:              # this category's own training settings, {section: {key: value}} (train_pose, train_completion, fit_primitives, train_segmentation)
      train_segmentation: {iterations: 1200}   # 400 -> 1,200: test accuracy 0.59 -> 0.73, 283 -> 312 grasps/object (docs/primitives.md)
  bowl:
    generator: bowl
    mesh_folder: ""
    up_axis: z
    open_top: true
    front: none
    symmetric: true
    size: [0.10, 0.25]
    size_measure: diameter
    width: []               # the bowl generator takes none (its size is the diameter)
    variants: taper_stretch
    shapenet_synset: "02880940"
    acronym_prefix: Bowl
    acronym_source: ../shared/data/acronym/grasps/Bowl_8bb057d18e2fcc4779368d1198f406e7_0.00039522838962311325.h5
    overrides: {}
  bottle:
    generator: bottle
    mesh_folder: ""
    up_axis: y
    open_top: false
    front: none
    symmetric: true
    size: [0.15, 0.35]
    size_measure: height
    width: []               # [] = 0.045-0.078, at most 0.3 of the height
    variants: stretch
    shapenet_synset: "02876657"
    acronym_prefix: Bottle
    acronym_source: ../shared/data/acronym/grasps/Bottle_3108a736282eec1bc58e834f0b160845_0.01685461529193486.h5
    overrides: {}           # 1,200 segmentation steps: test accuracy 0.47 -> 0.57 but no clear gain on real bottles (docs/primitives.md)
augment:
  source: procedural      # procedural | shapenet | acronym (then set root) | procedural+shapenet | procedural+acronym
  root: ""                # ShapeNetCore v2 or ACRONYM folder for real data
  real_share: 0.5         # mixed sources (procedural+shapenet / procedural+acronym): real share of n_base
  n_base: {mug: 12, bowl: 10, bottle: 15}   # base shapes per category (x9 / x9 / x5 with augmentation; 2, 2, 3 of them test: 18, 18, 15 test objects)
  test_fraction: 0.2      # base shapes held out per category, with all their variants
  augment: true           # TransGrasp taper/stretch variants
  up_axes: {}             # real data up-axis overrides of the registry's, e.g. {bottle: y, Mug_<id>: z}
  remesh_resolution: 128  # open / multi-part real meshes (and filled containers) are re-meshed watertight on this grid
  fill:                   # filled training containers (fgcore/dataset/fill.py: cups of coffee, bowls of fruit); test objects stay empty
    share: 0.0            # share of the open-top categories' training variants filled (0 = none)
    level: [0.3, 0.9]     # fill level, share of the cavity's depth
    heap_share: 0.5       # of the filled ones, share with a heap of balls on the fill
    heap_balls: [2, 6]
    heap_radius: [0.08, 0.2]  # ball radius, share of the larger horizontal extent
  segments: 48
  contact_sheet_columns: 10
render:
  views_per_object: 3       # single views per training object
  test_views_per_object: 4  # single views per test object
  width: 640                # Azure Kinect DK NFOV unbinned (640x576), central 480 rows
  height: 480
  fx_range: [500.0, 510.0]  # px, fx = fy (Azure Kinect NFOV fx ~ 504)
  principal_jitter: 3.0     # px around the image centre
  distance_range: [0.5, 0.95]       # m, camera to look-at point
  elevation_deg_range: [20.0, 65.0] # camera elevation above the table
  height_range: [0.15, 1.0]         # m, allowed camera heights
  target_jitter: 0.02       # m
  roll_deg: 5.0
  object_offset: 0.05       # m, object position on the table
  table_half_extents: [0.6, 0.4]    # m; table top is z = 0
  table_offset: 0.2         # m
  floor_depth: 0.75         # m below the table top
  min_range: 0.25           # m, sensor limits
  max_range: 3.86
  min_mask_pixels: 400
  border_margin: 4          # px: the whole object stays inside the image
  max_tries: 50
  noise:                    # set enabled: false for exact depth
    enabled: true
    axial_a: 0.0012         # sigma_z = a + b (z - 0.4)^2 + angle term (Nguyen et al. 2012)
    axial_b: 0.0019
    angle_coeff: 0.0001
    max_incidence_deg: 80.0
    edge_threshold: 0.02    # m
    edge_width: 1
    edge_dropout: 0.6
    flying_pixels: 0.1
    flying_max_jump: 0.1    # m: larger jumps give no return instead of a flying pixel
    pixel_dropout: 0.003
    quantize_mm: true
  depth_encoding: 16UC1     # 16UC1 (uint16 mm, lossless with quantize_mm) or 32FC1 (float32 m)
  depth_margin_px: 16       # views.mcap keeps depth within this many px of the object mask; -1 = whole frame
  max_objects: 0            # per category, 0 = all
  contact_sheet_views: 12
annotate_source:
  mode: procedural          # procedural (first train object of augment, our labeller) | acronym (categories.<c>.acronym_source; paper profile)
  n_grasps: 1500            # antipodal candidates labelled per source object (procedural)
  labels: flex              # acronym mode: flex (ACRONYM's labels) | sim (re-label with our simulator)
  antipodal:
    cone_angle: 0.3         # rad, friction cone half angle at both contacts
    max_width: 0.075        # m
    depth_min: -0.012       # m, contact depth jitter along the approach (deeper)
    standoff: 0.004         # m, towards the fingertips
    min_width: 0.002        # m, smallest contact distance
    oversample: 4           # surface samples per wanted candidate and round
    rolls: 8                # rolls tried per contact pair (first free of the coarse hand probes)
  open_start: true          # label fully open, as ACRONYM, the calibration, transfer's filter and evaluate
  processes: 2
  plot_grasps: 80
  scene_grasps: 500
sim:                        # the simulator's one parameter set (all fields: fgcore/sim/config.py, docs/sim.md)
  protocol: shake           # shake (ACRONYM-like) | lift
  time_step: 0.004166666666666667   # 1/240 s
  solver_iterations: 20
  density: 150.0            # kg/m^3, mass = max(min_mass, volume * density)
  min_mass: 0.05            # kg
  friction: 1.0
  spinning_friction: 0.1
  finger_force: null        # N per finger; null = the gripper's force (70 for both presets)
  finger_speed: 0.2         # m/s, closing speed per finger
  close_steps: 60           # most steps of the closing phase (stops early once settled)
  shake_amplitude: 0.01     # m
  shake_angle: 0.2          # rad
  shake_steps: 48           # 0.2 s, one period (docs/sim.md: calibration on 31 ACRONYM objects)
  shake_cycles: 1.0
  lift_height: 0.1          # m (protocol: lift)
  lift_steps: 96            # (protocol: lift)
  gravity: 9.81             # m/s^2 (protocol: lift)
  contact_distance: 0.003   # m, a finger touches the object below this distance
  min_tip_margin: 0.0       # m, contacts closer to the fingertip edge fail (0 = off)
  max_object_speed: 5.0     # m/s, faster is "unstable"
  pre_open_margin: 0.01     # m, given-width starts open this much wider
  decomposition_threshold: 0.05   # CoACD concavity threshold of the object
  max_convex_hulls: 32      # most convex parts per object
  decomposition_faces: 0    # decimate the mesh to at most this many faces before CoACD (0 = as it is)
  decomposition_effort: standard   # CoACD search: standard | fast
  min_closed_width: 0.0005  # m; 1-2 mm rims are pinches, not "fully closed"
  hull_tolerance: 0.0005    # m; convex parts simplified within 0.5 mm (2x faster trials)
  collision_margin: 0.006   # m; the object's contact surface grown by 6 mm (FleX-like near-contact starts)
  penetration_tolerance: 0.007  # m, against the grown parts (about 1 mm into the parts)
  contact_stiffness: 0.0    # N/m, soft contact (0 = Bullet's rigid contact; measured, off)
  contact_damping: 0.0      # with contact_stiffness
  contact_erp: 0.0          # contact error reduction (0 = Bullet's default; measured, off)
gripper: franka_panda        # the hand (fgcore/gripper.py PRESETS: franka_panda | robotiq_2f85, or {preset: ..., <field>: ...}; docs/gripper.md)
train_pose:                 # category-level 7-DoF pose estimator (fgcore/geometry/pose.py, docs/geometry.md)
  iterations: 3000          # ~65 s a category on 2 idle cores; 400 left the mug at 48 deg median
  batch_size: 32
  n_points: 256             # points sampled per partial cloud
  width: 64                 # PointNet width
  lr: 0.001
  aug_deg: 15.0             # rotation about the camera centre (exact augmentation)
  jitter: 0.001             # m
  min_points: 50
  synth:                    # extra training views rendered from the training meshes
    views_per_object: 3
    distance_range: [0.5, 0.95]
    elevation_deg_range: [20.0, 65.0]
    depth_noise: 0.0015     # m
    test_views_per_object: 4  # only used when the render stage has no test views
train_completion:           # TSDF -> occupancy 3D U-Net (fgcore/geometry/completion.py)
  resolution: 32
  trunc_voxels: 3.0
  channels: 8
  iterations: 1500          # ~3 min a category on 2 idle cores; test IoU still rises slowly beyond
  batch_size: 6
  lr: 0.003
  pos_weight: 3.0
  occupancy_threshold: 0.25
  fine_resolution: 64
  out_resolution: 64        # the implicit decoder's occupancy grid (thin walls need > 32)
  decoder_hidden: 64
  query_points: 2048        # decoder points per volume and iteration (exact inside labels)
  point_weight: 1.0
  n_near: 6000              # near-surface decoder points per object
  n_uniform: 2000           # uniform decoder points per object (also the reported test IoU)
  near_sigma: 0.01
  perturb_rot_deg: 8.0
  perturb_trans: 0.01       # m
  perturb_scale: 0.08
  max_views: 150            # training views used (evenly spaced), 0 = all
  variants: [truth, estimated, perturbed]  # poses each training view is canonicalised with
  synth:                    # keep equal to train_pose.synth (same views)
    views_per_object: 3
    distance_range: [0.5, 0.95]
    elevation_deg_range: [20.0, 65.0]
    depth_noise: 0.0015
    test_views_per_object: 4
infer_geometry:             # per test view pose, mesh, confidence, metrics (fgcore/geometry/infer.py)
  mise_base_resolution: 16
  mise_steps: 2
  threshold: 0.5
  min_points: 50
  n_eval_points: 10000
  n_iou_points: 50000
  oracle_pose: true         # also report completion metrics with the true pose
  max_views: 0              # 0 = all test views
  figure_views: 4
fit_source:                 # the source NSGF per category (fgcore/nsgf, docs/nsgf.md); paper values unless noted
  geometry: completion_features   # completion-net features + true-mesh occupancy (default) | completion | mesh (zero features)
  holdout_fraction: 0.2     # label grasps withheld for the held-out metrics
  model: {feature_dim: 16, trunk_layers: 8, trunk_hidden: 128, trunk_out: 128, head_layers: 4, head_hidden: 64, omega_0: 30.0, max_width: 0.08}
  targets: {n_surface: 20000, radius: 0.005, contact_margin: 0.003}
  fit: {iterations: 200, lr: 0.0001, points_per_iteration: 2000, lambda_reg: 0.1, width_weight: 1.0, rotation_weight: 1.0, rotation_loss: vector, balance_validity: false}
  infer:                    # dense inference (fgcore/nsgf/infer.py InferConfig)
    n_points: 5000
    width_step: 0.001       # m, width search scan step
    width_bisect: 8
    width_from_completion: true
    pregrasp_margin: 0.01   # m, collision check at the width + margin
    collision_spacing: 0.008  # m, gripper box point spacing
    collision_level: 0.4    # occupancy above this collides
    table_clearance: 0.0    # m
    surface_points: 4096    # object points tested against the gripper boxes
    penetration_tolerance: 0.002  # m
    observed_points: 4096   # unused here: the source is a known mesh, no view (transfer.infer uses it)
    contact_cone_deg: 45.0  # drop grasps whose closing axis is > this from a contact's normal (atan of sim.friction 1.0; 90 = off)
    reaim: []               # rejected grasps (off_cone, object, table) re-aimed along their contact's inward normal and checked again; [] = dropped
    collision_rolls_deg: []   # colliding grasps retried rolled about their closing axis by these angles (deg); [] = dropped
  field_views: 1            # rendered views fused for the source's ShapeField
  mesh_field_resolution: 64 # grid of the geometry: mesh field
  sim_label_grasps: 100     # label grasps re-simulated for labels_sim_success
  plot_grasps: 150
  scene_grasps: 500
  sim_grasps: 300           # inferred grasps simulated per source (0 = all)
  sim_start_filter: true    # drop inferred grasps that start inside the simulator's object (exact start test, as the labeller)
  sim_open_start: true      # simulate fully open, as the labels, the transfer filter and evaluate
  torch_threads: 1          # 0 = base.threads; 1 is much faster on a shared, loaded 2-core machine
fit_primitives:             # DualSDF-style sphere auto-decoder per category (fgcore/primitives, docs/primitives.md)
  n_spheres: 256            # N_S (paper)
  latent_dim: 32
  hidden: 256
  layers: 3
  smooth_k: 0.004           # smooth-min temperature (normalised units): -k logsumexp(-d/k)
  clamp: 0.1                # clamped L1 (normalised)
  near_band: 0.02
  near_weight: 4.0
  latent_reg: 0.001
  radius_reg: 0.001
  iterations: 600           # decoder fit steps (paper-like profile: 5000)
  shapes_per_batch: 8
  points_per_shape: 1024
  lr: 0.003
  lr_latent: 0.005
  test_iterations: 150      # frozen-decoder latent fit of the test shapes
  test_lr: 0.01
  n_near: 6000
  n_uniform: 3000
  cube: 0.55                # half-size of the uniform sampling cube (normalised)
  sigma_near: 0.005         # near-surface Gaussian offsets (normalised), half the near samples
  sigma_far: 0.03           # the other half
  bandwidth: 0.06           # Mean Shift bandwidth (normalised) of the stored surface centres
  label_points: 4096        # labelled surface points per shape
  max_error: 0.03           # normalised near-surface |SDF error| above which a fit counts as diverged
  min_area: 0.00001         # m^2: smaller meshes are skipped
  plot_instances: 8
  max_train_shapes: null
train_segmentation:         # DGCNN-style point segmentation of primitive labels (paper profile: 10000 iters, batch 12)
  iterations: 400
  batch_size: 8
  lr: 0.0005                # paper
  n_points: 2048            # paper
  k: 10
  width: 32
  noise: 0.004              # normalised jitter
  bandwidth: 0.06           # Mean Shift bandwidth (normalised) in primitive_centres
  log_every: 20
  eval_every: 100
transfer:                   # NSGF transfer to targets + the two baselines (fgcore/transfer, docs/evaluation.md)
  max_targets: 12           # test objects per category, evenly spread (one view each); 0 = all
  max_per_primitive: 5      # paper: <= 5 grasps per primitive approximate the source NSGF
  primitive_points: 2048
  sim_filter: true          # false = ablation A3
  pre_fit: true             # false = ablation A2 (fine-tune from scratch)
  width_from_completion: true   # false = ablation A1 (coarse width)
  verify_top: 10            # the 10 best-ranked grasps simulated on the completed mesh; those that hold go first (0 = rank by confidence only)
  verify_perturbations: 4   # each verified grasp also simulated under this many object-pose errors; those holding more go first (0 = off)
  verify_order: torque_arm  # ties among equally verified grasps: torque_arm (smallest lever of gravity about the closing axis first) | confidence
  verify_translation: 0.005 # m, shift of each pose error
  verify_rotation_deg: 5.0  # deg, turn of each pose error
  max_contact_shift: 0.02
  reseat_rolls_deg: []      # moved grasps whose hand starts in the object are retried rolled about their closing axis ([] = as moved, the paper; measured worse, docs/nsgf.md)
  filter_decomposition_threshold: 0.15  # CoACD threshold of the completed mesh in the filter (coarser: a new mesh each target)
  filter_max_hulls: 12
  filter_decomposition_faces: 4000   # the completed mesh decimated to 4,000 faces before CoACD (0 = as it is)
  filter_decomposition_effort: fast  # the filter's decomposition: CoACD fast | standard, or vhacd (pybullet V-HACD: faster on new meshes, coarser; docs/sim.md)
  filter_open_start: true   # filter trials start fully open (as the labels and evaluate)
  fit: {iterations: 40, lr: 0.0001, points_per_iteration: 2000, lambda_reg: 0.1, width_weight: 1.0, rotation_weight: 1.0, rotation_loss: vector, balance_validity: true}   # paper: 40 iterations; class-balanced validity BCE (few survivors)
  targets: {n_surface: 0, radius: 0.005, contact_margin: 0.003}   # label only the transferred contacts (see docs/evaluation.md)
  infer:                    # collision check fully open, as the filter and evaluate start (open_start)
    n_points: 5000
    width_step: 0.001
    width_bisect: 8
    width_from_completion: true
    pregrasp_margin: 0.08
    collision_spacing: 0.008
    collision_level: 0.4
    table_clearance: 0.0
    surface_points: 4096
    penetration_tolerance: -0.002  # m; negative = the hand must clear the completed surface and the observed points by 2 mm (the simulator's parts bulge into cavities)
    observed_points: 4096   # observed depth points (the view's cloud, estimated frame) the open hand must also clear; 0 = off (paper)
    contact_cone_deg: 45.0
    reaim: [off_cone, object]  # off-cone and object-colliding grasps re-aimed along their contact's inward normal, width searched again, checked again (docs/nsgf.md, 24 Dec); "table" may be added (measured, not shipped: 25 Dec)
    collision_rolls_deg: [45, -45, 90, -90]  # colliding grasps retried rolled about their closing axis (first free kept; docs/nsgf.md, 22 Dec)
  baselines: true
evaluate:                   # simulation on the true meshes (fgcore/evaluation)
  max_scored: 40            # grasps scored per object and method (uniform sample + the best); 0 = all
  methods: [funcgrasp, fixed_transfer, antipodal_cloud]
  modes: [executed, canonical]
  open_start: true          # gripper fully open at the start (the calibrated protocol); false = start at the predicted width
evaluate_real:              # the real test set: predict on real ACRONYM objects vs their FleX labels (fgcore/evaluation/real.py, docs/evaluation.md)
  root: auto                # auto = ../shared/data/acronym_more when present (licensed, not in the repository), else recorded as absent; "" = off
  split: all                # all | tune | val (params/sim_split.yaml: tune settings on tune, report val)
  views: 1                  # views per object
  radius: 0.02              # m, a prediction within this of a successful FleX label counts
  simulate: false           # also simulate on the true meshes (~25 min of cold CoACD for 45 objects; cached after)
  simulate_baseline: true   # with simulate: the antipodal baseline too
  max_scored: 40            # with simulate: grasps simulated per view and method
  up: detect                # detect (from the shape) | registry (the category's up_axis)
  limit: 0                  # at most this many objects per category (0 = all)
predict:                    # `funcgrasp predict` (not a DVC stage; fgcore/predict.py PredictConfig)
  segment:                  # table-top segmentation when no mask is given
    plane_distance: 0.008   # m, RANSAC inlier distance of the table plane
    min_height: 0.006       # m above the plane
    max_height: 0.45
    cluster_eps: 0.015      # m, DBSCAN neighbourhood
    min_cluster_points: 30
    min_mask_pixels: 150    # smaller masks are an error
    voxel: 0.004            # m
  min_points: 50            # fewest valid depth points in the mask
  table_clearance: 0.0      # m, grasps closer to the observed table are dropped
  check_table: true
  mesh_faces: 4000          # completed mesh decimated to this many faces before transfer (2, 1.5 or 3 x where that folds the mesh through itself; 0 = keep)
  scene_grasps: 300
  figure_grasps: 10
  max_cloud_points: 60000
  filter_decomposition_effort: ""   # the filter's decomposition of each frame's completed mesh: "" = transfer's; fast | standard | vhacd
