site_name: cfr-gym
site_description: Gymnasium environments for a compliant-framed wheeled modular mobile robot
docs_dir: docs
site_dir: site
strict: true
theme:
  name: mkdocs
nav:
  - Home: index.md
  - Environments: environments.md
  - Model: model.md
  - Baselines: baselines.md
  - Benchmark: benchmark.md
  - Results files: results.md
  - Architecture: architecture.md
  - Installing: installing.md
  - Training: training.md
  - RL clients: clients.md
  - Beyond one machine: scaling.md
  - Bad inputs: bad_inputs.md
  - What is trusted: security.md
validation:
  links:
    not_found: warn
    unrecognized_links: warn
