# Local runs (picked up automatically: `snakemake` in the repo root uses profiles/default).
cores: 2
printshellcmds: false
keep-going: true
rerun-incomplete: true
latency-wait: 5
show-failed-logs: true
