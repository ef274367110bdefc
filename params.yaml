# The embedded default profile: honest and small enough for a 2-core CPU.
# The paper's sizes are in params/paper.yaml (see README, "Profiles").
base:
  seed: 0
  threads: 2
  categories: [mug, bowl, bottle]
augment:
  source: procedural      # procedural | shapenet | acronym (then set root)
  root: ""                # ShapeNetCore v2 or ACRONYM folder for real data
  n_base: {mug: 12, bowl: 10, bottle: 10}   # base shapes per category (x9 / x9 / x5 with augmentation)
  test_fraction: 0.2      # base shapes held out per category, with all their variants
  augment: true           # TransGrasp taper/stretch variants
  size_ranges: {mug: [0.08, 0.13], bowl: [0.10, 0.25], bottle: [0.15, 0.35]}  # m: mug/bottle height, bowl diameter
  up_axes: {}             # real data up-axis overrides, e.g. {bottle: y, Mug_<id>: z}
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
    pixel_dropout: 0.003
    quantize_mm: true
  depth_encoding: 32FC1     # 32FC1 (float32 m) or 16UC1 (uint16 mm)
  max_objects: 0            # per category, 0 = all
  contact_sheet_views: 12
