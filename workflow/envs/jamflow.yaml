# The software of every rule, for `snakemake --use-conda`: Python 3.11 and, through pip, exactly
# the packages of environment.lock (pinned, hashes checked), the same that `make venv` installs into
# .venv. jamflow itself runs from the checkout's src/ (workflow/rules/common.smk, JAMFLOW). `make`
# does not use this file: without --use-conda the rules run the interpreter that runs Snakemake.
# Snakemake names an environment by this text, not by the lock's: after `make lock`, remove
# .snakemake/conda so that --use-conda builds it again.
channels:
  - conda-forge
  - nodefaults
dependencies:
  - python=3.11
  - pip
  - pip:
      - --require-hashes
      - -r ../../environment.lock
