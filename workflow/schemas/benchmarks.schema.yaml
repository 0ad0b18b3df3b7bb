$schema: "https://json-schema.org/draft/2020-12/schema"
description: jamflow benchmarks (config/benchmarks.yaml, the `benchmarks` target)
type: object
additionalProperties: false
required: [accuracy, solver, statistics, scaling]
definitions:
  positive: {type: number, exclusiveMinimum: 0}
  phi: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1}
  seeds:
    type: array
    minItems: 1
    uniqueItems: true
    items: {type: integer, minimum: 0}
  sweep:
    type: array
    minItems: 2
    uniqueItems: true
    items: {$ref: "#/definitions/positive"}
  repeats: {type: integer, minimum: 1, maximum: 10, default: 2}
properties:
  description: {type: string}
  accuracy:
    type: object
    additionalProperties: false
    required: [flow, jam, sweeps]
    properties:
      repeats: {$ref: "#/definitions/repeats"}
      flow:
        type: object
        additionalProperties: false
        required: [dim, n, phi, seeds, transient, window]
        properties:
          dim: {type: integer, enum: [2, 3]}
          n: {type: integer, minimum: 4, multipleOf: 2}
          phi: {$ref: "#/definitions/phi"}
          seeds: {$ref: "#/definitions/seeds"}
          transient: {type: number, minimum: 0}
          window: {$ref: "#/definitions/positive"}
          samples: {type: integer, minimum: 1, default: 20}
      jam:
        type: object
        additionalProperties: false
        required: [dim, n, phi, seeds, max_strain]
        properties:
          dim: {type: integer, enum: [2, 3]}
          n: {type: integer, minimum: 4, multipleOf: 2}
          phi: {$ref: "#/definitions/phi"}
          seeds: {$ref: "#/definitions/seeds"}
          max_strain: {$ref: "#/definitions/positive"}
      sweeps:
        description: EngineConfig settings swept one at a time; the smallest value is the reference
        type: object
        minProperties: 1
        additionalProperties: {$ref: "#/definitions/sweep"}
  solver:
    type: object
    additionalProperties: false
    required: [cases]
    properties:
      repeats: {$ref: "#/definitions/repeats"}
      cases:
        type: array
        minItems: 1
        items:
          type: object
          additionalProperties: false
          required: [dim, n, phi, seeds, warmup, strain]
          properties:
            dim: {type: integer, enum: [2, 3]}
            n: {type: integer, minimum: 4, multipleOf: 2}
            phi: {$ref: "#/definitions/phi"}
            seeds: {$ref: "#/definitions/seeds"}
            warmup: {type: number, minimum: 0}
            strain: {$ref: "#/definitions/positive"}
  statistics:
    type: object
    additionalProperties: false
    properties:
      n_min: {type: integer, minimum: 2, default: 3}
      n_sizes: {type: integer, minimum: 1, default: 6}
      subsets: {type: integer, minimum: 1, default: 20}
      n_boot: {type: [integer, "null"], minimum: 10, default: null}
      targets:
        type: array
        minItems: 1
        items: {$ref: "#/definitions/positive"}
        default: [0.1, 0.05]
      n_ref: {type: integer, minimum: 1, default: 300}
      seed: {type: integer, minimum: 0, default: 0}
  scaling:
    type: object
    additionalProperties: false
    required: [ensembles, warmup, strain]
    properties:
      ensembles:
        type: array
        minItems: 1
        items:
          type: object
          additionalProperties: false
          required: [dim, phi, sizes]
          properties:
            dim: {type: integer, enum: [2, 3]}
            phi: {$ref: "#/definitions/phi"}
            sizes:
              type: array
              minItems: 1
              uniqueItems: true
              items: {type: integer, minimum: 4, multipleOf: 2}
      seed: {type: integer, minimum: 0, default: 1}
      warmup: {type: number, minimum: 0}
      strain: {$ref: "#/definitions/positive"}
      min_events: {type: integer, minimum: 1, default: 200}
      windows: {type: integer, minimum: 1, default: 2}
      max_seconds: {$ref: "#/definitions/positive"}
      warmup_max_seconds: {$ref: "#/definitions/positive"}
