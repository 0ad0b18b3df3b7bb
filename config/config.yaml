# Which scene to build: a file config/scenes/<scene>.yaml (smoke, default, paper).
# `snakemake --config scene=smoke` switches; targets under results/<scene>/ build that scene
# whatever this says. Other top-level keys given here or with --config override the scene's.
scene: default
