$schema: "https://json-schema.org/draft/2020-12/schema"
description: A jamflow scene (config/scenes/<scene>.yaml merged with config/config.yaml)
type: object
additionalProperties: false
required: [scene, shear_jam, prune, spectra, flow, fits]
definitions:
  seeds:
    description: "{first, count} or an explicit list of seeds"
    oneOf:
      - type: object
        additionalProperties: false
        required: [first, count]
        properties:
          first: {type: integer, minimum: 0, maximum: 9223372036854675807}
          count: {type: integer, minimum: 1}
      - type: array
        minItems: 1
        uniqueItems: true
        items: {type: integer, minimum: 0, maximum: 9223372036854775807}
  phi:
    type: number
    exclusiveMinimum: 0
    exclusiveMaximum: 1
  window:
    type: array
    minItems: 2
    maxItems: 2
    items: {type: [number, "null"]}
  positive: {type: number, exclusiveMinimum: 0}
properties:
  scene: {type: string, pattern: "^[A-Za-z0-9_-]+$"}
  description: {type: string}
  shear_jam:
    type: object
    additionalProperties: false
    required: [ensembles, min_strain, max_strain]
    properties:
      ensembles:
        type: array
        minItems: 1
        items:
          type: object
          additionalProperties: false
          required: [dim, n, phi, seeds]
          properties:
            dim: {type: integer, enum: [2, 3]}
            n: {type: integer, minimum: 4, multipleOf: 2}
            phi: {$ref: "#/definitions/phi"}
            seeds: {$ref: "#/definitions/seeds"}
      min_strain: {type: number, minimum: 0}
      max_strain: {$ref: "#/definitions/positive"}
      target_jammed: {type: integer, minimum: 0, default: 0}
      runs_per_job:
        description: >-
          consecutive seeds of an ensemble run in one job (one process: saves its ~3 CPU s of start-up
          per run; a rerun or failure concerns the whole job)
        type: integer
        minimum: 1
        default: 1
  snapshot:
    type: object
    additionalProperties: false
    default: {dim: 2}
    properties:
      dim: {type: integer, enum: [2, 3], default: 2}
  engine:
    description: >-
      optional overrides of the engine's user settings; their names, units and bounds come from
      jamflow.engine.settings (settings_schema), checked by jamflow.pipeline.scenes.load_scene
    type: object
    default: {}
  prune:
    type: object
    additionalProperties: false
    properties:
      m_dense: {type: integer, minimum: 0, default: 20}
      n_log: {type: integer, minimum: 0, default: 25}
      delta_z_max: {$ref: "#/definitions/positive"}
      dims:
        description: >-
          dimensions whose jammed states are pruned (constructed configurations: Fig. 2, Fig. 3,
          Table 1); the others serve Fig. 1 only
        type: array
        minItems: 1
        uniqueItems: true
        items: {type: integer, enum: [2, 3]}
        default: [2, 3]
  spectra:
    type: object
    additionalProperties: false
    required: [delta_z]
    properties:
      delta_z:
        type: array
        minItems: 1
        items: {$ref: "#/definitions/positive"}
      p_bins: {type: integer, minimum: 1, default: 4}
      omega_grid:
        type: object
        additionalProperties: false
        default: {lo: 1.0e-4, hi: 3.0, n_bins: 60}
        properties:
          lo: {$ref: "#/definitions/positive"}
          hi: {$ref: "#/definitions/positive"}
          n_bins: {type: integer, minimum: 2}
      delta: {type: number, default: 0.35}
  flow:
    type: object
    additionalProperties: false
    required: [ensembles, transient, strain, sample_every]
    properties:
      ensembles:
        type: array
        minItems: 1
        items:
          type: object
          additionalProperties: false
          required: [dim, n, phi, seeds]
          properties:
            dim: {type: integer, enum: [2, 3]}
            n: {type: integer, minimum: 4, multipleOf: 2}
            phi:
              type: array
              minItems: 1
              items: {$ref: "#/definitions/phi"}
            seeds: {$ref: "#/definitions/seeds"}
      transient: {type: number, minimum: 0}
      strain: {$ref: "#/definitions/positive"}
      sample_every: {$ref: "#/definitions/positive"}
  fits:
    type: object
    additionalProperties: false
    properties:
      theta_window: {$ref: "#/definitions/window"}
      omega_p_window: {$ref: "#/definitions/window"}
      p_dz_window: {$ref: "#/definitions/window"}
      n_boot: {type: integer, minimum: 0, default: 1000}
      theta_m_max: {type: integer, minimum: 2, maximum: 1000, default: 20}
      theta_for_table: {type: string, enum: [order_statistics, tail_fit], default: order_statistics}
      fstar_u_hi: {type: number, exclusiveMinimum: 0, maximum: 10, default: 0.5}
