$schema: "https://json-schema.org/draft/2020-12/schema"
description: >-
  A jamflow scene (config/scenes/<scene>.yaml merged with config/config.yaml). The bounds and defaults
  of its numeric and choice settings are those of jamflow.core.bounds (SCENE_SETTINGS; held equal by
  tests/test_settings.py)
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
    minimum: 0.001
    exclusiveMaximum: 1
  n: {type: integer, minimum: 2, maximum: 200000, multipleOf: 2}
  window:
    type: array
    minItems: 2
    maxItems: 2
    items: {type: [number, "null"]}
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
            n: {$ref: "#/definitions/n"}
            phi: {$ref: "#/definitions/phi"}
            seeds: {$ref: "#/definitions/seeds"}
      min_strain: {type: number, minimum: 0, maximum: 10000.0, default: 2.0}
      max_strain: {type: number, exclusiveMinimum: 0, maximum: 10000.0, default: 20.0}
      target_jammed: {type: integer, minimum: 0, maximum: 100000, default: 0}
      runs_per_job:
        description: >-
          consecutive seeds of an ensemble run in one job (one process: saves its ~3 CPU s of start-up
          per run; a rerun or failure concerns the whole job)
        type: integer
        minimum: 1
        maximum: 100000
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
      m_dense: {type: integer, minimum: 0, maximum: 1000000, default: 20}
      n_log: {type: integer, minimum: 0, maximum: 10000, default: 25}
      delta_z_max: {type: number, exclusiveMinimum: 0, maximum: 6.0, default: 1.0}
      singular_tol: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1.0, default: 1.0e-12}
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
        items: {type: number, exclusiveMinimum: 0, maximum: 6.0}
      p_bins: {type: integer, minimum: 1, maximum: 1000, default: 4}
      omega_grid:
        type: object
        additionalProperties: false
        default: {lo: 1.0e-4, hi: 3.0, n_bins: 60}
        properties:
          lo: {type: number, exclusiveMinimum: 0, maximum: 100.0, default: 1.0e-4}
          hi: {type: number, exclusiveMinimum: 0, maximum: 100.0, default: 3.0}
          n_bins: {type: integer, minimum: 2, maximum: 10000, default: 60}
      delta: {type: number, minimum: 0, maximum: 2.0, default: 0.35}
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
            n: {$ref: "#/definitions/n"}
            phi:
              type: array
              minItems: 1
              items: {$ref: "#/definitions/phi"}
            seeds: {$ref: "#/definitions/seeds"}
      transient: {type: number, minimum: 0, maximum: 10000.0, default: 1.0}
      strain: {type: number, exclusiveMinimum: 0, maximum: 10000.0}
      sample_every: {type: number, exclusiveMinimum: 0, maximum: 10000.0}
  fits:
    type: object
    additionalProperties: false
    properties:
      theta_window: {$ref: "#/definitions/window"}
      omega_p_window: {$ref: "#/definitions/window"}
      p_dz_window: {$ref: "#/definitions/window"}
      n_boot: {type: integer, minimum: 0, maximum: 100000, default: 1000}
      theta_m_max: {type: integer, minimum: 2, maximum: 1000, default: 20}
      theta_for_table: {type: string, enum: [order_statistics, tail_fit], default: order_statistics}
      fstar_u_hi: {type: number, exclusiveMinimum: 0, maximum: 10, default: 0.5}
