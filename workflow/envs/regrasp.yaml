# Software of every rule, for `snakemake --use-conda` (optional: `make run` uses .venv).
# The pip section installs this project (pinned dependencies in pyproject.toml).
channels:
  - conda-forge
dependencies:
  - python=3.11
  - pip
  - libusb
  - pip:
      - -e ../..
