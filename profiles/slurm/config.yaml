# SLURM via snakemake-executor-plugin-slurm:
#   snakemake --profile profiles/slurm --config scene=paper
# Set your account / partition below (or with SBATCH defaults). Aggregation, figure and table rules
# are localrules (run on the submit host). Runtimes are minutes; they fit the paper scene
# (3D N = 1000): see config/scenes/paper.yaml for the cost estimate.
executor: slurm
jobs: 200
latency-wait: 60
keep-going: true
rerun-incomplete: true
retries: 1
default-resources:
  slurm_account: ""
  slurm_partition: ""
  mem_mb: 2000
  runtime: 60
  cpus_per_task: 1
set-resources:
  warm_numba: {runtime: 15, mem_mb: 2000}
  shear_jam: {runtime: 720, mem_mb: 2000}
  flow_run: {runtime: 1440, mem_mb: 3000}
  prune: {runtime: 60, mem_mb: 4000}
  spectra_constructed: {runtime: 120, mem_mb: 8000}
  spectra_flow: {runtime: 240, mem_mb: 8000}
  flow_analysis: {runtime: 60, mem_mb: 4000}
  agg_jammed_forces: {runtime: 30, mem_mb: 8000}
  agg_flow_forces: {runtime: 60, mem_mb: 16000}
  agg_dos: {runtime: 60, mem_mb: 16000}
# Many short analysis jobs per SLURM job: group prune + spectra of one state.
groups:
  prune: per_state
  spectra_constructed: per_state
group-components:
  per_state: 20
