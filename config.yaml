# regrasp workflow configuration (validated against workflow/schemas/config.schema.yaml)

# folder scanned for objects (obj, stl, ply, off, glb, gltf meshes; ply, pcd, xyz, xyzn point
# clouds; wkt, svg polygons)
dataset: data/objects
# everything the workflow writes goes here
results: results
# one seed for CoACD, contact sampling and random queries
seed: 0

mesh:
  # quadric decimation target (open3d)
  target_faces: 2000

segment:
  # CoACD concavity threshold in (0, 1]: smaller gives more, tighter parts
  threshold: 0.1
  # at most this many convex parts (-1: no limit)
  max_parts: 8
  # CoACD sampling and pre-processing resolutions
  resolution: 1000
  preprocess_resolution: 30
  # iterations of CoACD's tree search per cut (its own default is 150; 60 gives parts of
  # the same total hull volume on the mug, in 24 s instead of 40 s)
  mcts_iterations: 60
  # planar facets: normals within this angle (degrees) are coplanar
  facet_angle_deg: 1.0
  # facets smaller than this share of the surface area are dropped
  facet_min_area: 0.0
  # facets come from a coarse model, a closed polyhedron of at most continuous.max_facets
  # facets: decimations of the surface from this many faces up, and convex hulls; the
  # one with the fewest facets within coarse_error of the surface (two-sided Hausdorff
  # distance, a fraction of the diagonal) is kept, else the one nearest the surface
  facet_faces: 24
  coarse_error: 0.05

contacts:
  # contacts sampled per object (the discrete graph tests C(count, 4) grasps)
  count: 60

graph:
  # jobs per object's graph enumeration (equal rank ranges of the C(count, 4) subsets,
  # joined by one gather job into the same tables); more than 1 for many contacts
  shards: 1
  # an object whose graph job, a shard of it or its gather would need more memory (GB) or
  # longer on one core (hours) than this is rejected before it starts, with the estimate
  max_gb: 16
  max_hours: 24

friction:
  mu: 0.5
  cone_edges: 8
  # relative friction margin: the cone used is mu * (1 - margin)
  margin: 0.01
  # the graph at these smaller frictions (the sweep table), from each grasp's mu_min
  sweep: [0.1, 0.2, 0.3, 0.4]

slides:
  # finger slides on the decimated mesh for the contact sets (geodesic paths, potpourri3d)
  enabled: true
  # a contact slides to its this many nearest contacts (by geodesic distance) ...
  neighbours: 6
  # ... within this geodesic distance (a fraction of the object's radius)
  radius: 0.5
  # samples along a slide at most this far apart (a fraction of the object's radius),
  # and both sides of every edge crossing
  step: 0.1
  # two fingers sliding at once (checked lazily during the search)
  two_finger: true

hand:
  # true: a spare finger (4 + 1), switches and slides mix; false: a 4-finger hand, slides only
  spare_finger: true
  # the least distance between two fingers (a fraction of the object's diagonal)
  min_separation: 0
  # half-spaces [a, b, c, d] (object coordinates) no finger may enter: a x + b y + c z > d
  keep_out: []
  # the object rests on a table: e.g. {up: [0, 0, 1], clearance: 0.1} keeps fingers 0.1
  # diagonals above its lowest point along up (null: no table). <name>.hand.yaml beside an
  # object sets these three keys for that object
  table: null

plans:
  # random regrasp queries per object (half within one component, half across)
  queries: 20
  # robust: least friction needed inside the plan (the highest critical friction of its
  # grasps and slide samples between start and goal), then fewest lifts, then shortest
  # slides; lifts: fewest finger lifts, then shortest total slide length (switches and
  # slides); switches: fewest switches, then strongest weakest grasp; widest: strongest
  # weakest grasp (both switches only, as without slides)
  objective: robust
  # lifts beyond the fewest that a plan may spend: robust, for less friction (null: any
  # number); switches, for a stronger weakest grasp (null: none)
  extra_switches: null

continuous:
  # the continuous switching graph over facets (3D) and polygon edges (2D)
  # at most this many facets (C(40, 4) = 91,390 tuples); an object with more
  # uses its largest ones (stats facet_note says how many, facet_size_share of the area)
  max_facets: 40
  # the facets: "surface", convex patches of the decimated mesh whose normals stay within
  # max_deviation_deg, the cones narrowed by the largest deviation among those used (plans
  # hold on the real surface); "coarse", the coarse model's facets (no narrowing)
  elements: surface
  max_deviation_deg: 10
  # 2D: sub-cone choices tried per tuple; convex pieces kept per tuple (at least:
  # objects with few tuples keep up to 16)
  max_choices: 4
  max_pieces: 2
  # 3D: random grasps per tuple that stresses are fitted to, at least (objects with
  # few tuples fit up to 64; 0: none)
  fit_samples: 8
  # random grasps sampled to measure how much of force closure the sets cover
  coverage_samples: 2000
  # random switch-and-slide queries per object
  queries: 10
