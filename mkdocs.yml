site_name: cfr-gym
site_description: Gymnasium environments for a compliant-framed wheeled modular mobile robot
site_url: https://cfr-gym.github.io/cfr-gym/
repo_url: https://github.com/cfr-gym/cfr-gym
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
  - API reference:
      - Environments: api/envs.md
      - Simulator: api/sim.md
      - Baselines: api/baselines.md
      - Evaluation: api/evaluation.md
      - Paths: api/paths.md
      - Tasks: api/tasks.md
# the API reference reads the package in its installed layout (cfr_gym.baselines is the folder baselines/)
hooks:
  - tools/mkdocs_api_layout.py
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          options:
            docstring_style: google
            # the docstrings describe gains that go together on one line ("k1, k2, k3: ..."), and give
            # units in the text rather than types (the signatures carry the types)
            docstring_options:
              warn_unknown_params: false
              warn_missing_types: false
            show_root_heading: true
            show_source: false
            members_order: source
            separate_signature: true
            show_signature_annotations: true
validation:
  links:
    not_found: warn
    unrecognized_links: warn
