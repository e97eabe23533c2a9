$schema: "https://json-schema.org/draft/2020-12/schema"
description: configuration of the regrasp workflow
type: object
additionalProperties: false
properties:
  dataset:
    type: string
    minLength: 1
    default: data/objects
    description: folder scanned for objects
  results:
    type: string
    minLength: 1
    default: results
    description: output folder
  seed:
    type: integer
    minimum: 0
    default: 0
  mesh:
    type: object
    additionalProperties: false
    default: {}
    properties:
      target_faces:
        type: integer
        minimum: 8
        maximum: 1000000
        default: 2000
  segment:
    type: object
    additionalProperties: false
    default: {}
    properties:
      threshold:
        type: number
        exclusiveMinimum: 0
        maximum: 1
        default: 0.1
      max_parts:
        type: integer
        minimum: -1
        not: {const: 0}
        default: 8
      resolution:
        type: integer
        minimum: 100
        default: 1000
      preprocess_resolution:
        type: integer
        minimum: 10
        default: 30
      mcts_iterations:
        type: integer
        minimum: 1
        maximum: 10000
        default: 60
      facet_angle_deg:
        type: number
        exclusiveMinimum: 0
        maximum: 45
        default: 1.0
      facet_min_area:
        type: number
        minimum: 0
        exclusiveMaximum: 1
        default: 0.0
      facet_faces:
        type: integer
        minimum: 4
        maximum: 100000
        default: 24
      coarse_error:
        type: number
        exclusiveMinimum: 0
        maximum: 1
        default: 0.05
  contacts:
    type: object
    additionalProperties: false
    default: {}
    properties:
      count:
        type: integer
        minimum: 4
        maximum: 400
        default: 60
  graph:
    type: object
    additionalProperties: false
    default: {}
    properties:
      shards:
        type: integer
        minimum: 1
        maximum: 4096
        default: 1
        description: jobs per object's graph enumeration (scatter/gather)
      max_gb:
        type: number
        exclusiveMinimum: 0
        default: 16
        description: an object whose graph job (or a shard, or the gather) would need more memory is rejected before it starts
      max_hours:
        type: number
        exclusiveMinimum: 0
        default: 24
        description: an object whose graph job (or a shard) would take longer on one core is rejected before it starts
  friction:
    type: object
    additionalProperties: false
    default: {}
    properties:
      mu:
        type: number
        minimum: 0
        maximum: 10
        default: 0.5
      cone_edges:
        type: integer
        minimum: 3
        maximum: 64
        default: 8
      margin:
        type: number
        minimum: 0
        exclusiveMaximum: 1
        default: 0.01
      sweep:
        description: frictions (each at most mu) of the sweep table
        type: array
        items:
          type: number
          exclusiveMinimum: 0
          maximum: 10
        maxItems: 64
        default: [0.1, 0.2, 0.3, 0.4]
  slides:
    type: object
    additionalProperties: false
    default: {}
    properties:
      enabled:
        type: boolean
        default: true
      neighbours:
        type: integer
        minimum: 1
        maximum: 64
        default: 6
      radius:
        type: number
        exclusiveMinimum: 0
        maximum: 4
        default: 0.5
      step:
        type: number
        exclusiveMinimum: 0
        maximum: 1
        default: 0.1
      two_finger:
        type: boolean
        default: true
  hand:
    type: object
    additionalProperties: false
    default: {}
    properties:
      spare_finger:
        type: boolean
        default: true
      min_separation:
        type: number
        minimum: 0
        exclusiveMaximum: 1
        default: 0
      keep_out:
        type: array
        items:
          type: array
          items:
            type: number
          minItems: 4
          maxItems: 4
        default: []
      table:
        type: [object, "null"]
        additionalProperties: false
        required: [up, clearance]
        properties:
          up:
            type: array
            items:
              type: number
            minItems: 3
            maxItems: 3
          clearance:
            type: number
            minimum: 0
        default: null
  plans:
    type: object
    additionalProperties: false
    default: {}
    properties:
      queries:
        type: integer
        minimum: 0
        maximum: 100000
        default: 20
      objective:
        type: string
        enum: [robust, lifts, switches, widest]
        default: robust
      extra_switches:
        type: [integer, "null"]
        minimum: 0
        maximum: 8
        default: null
  continuous:
    type: object
    additionalProperties: false
    default: {}
    properties:
      max_facets:
        type: integer
        minimum: 3
        maximum: 200
        default: 40
      elements:
        type: string
        enum: [surface, coarse]
        default: surface
      max_deviation_deg:
        type: number
        exclusiveMinimum: 0
        maximum: 20
        default: 10
      max_choices:
        type: integer
        minimum: 1
        maximum: 64
        default: 4
      max_pieces:
        type: integer
        minimum: 1
        maximum: 64
        default: 2
      fit_samples:
        type: integer
        minimum: 0
        maximum: 256
        default: 8
      coverage_samples:
        type: integer
        minimum: 0
        maximum: 1000000
        default: 2000
      queries:
        type: integer
        minimum: 0
        maximum: 10000
        default: 10
