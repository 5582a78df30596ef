# pre-commit install   (then every commit runs these; `pre-commit run --all-files` runs them by hand)
# ruff from PyPI in the range pyproject.toml's test extra allows; mypy from the project's own venv (the README's
# set-up), with the command CI runs, since it must import the package and its dependencies.
repos:
  - repo: local
    hooks:
      - id: ruff-check
        name: ruff check --fix
        language: python
        additional_dependencies: ["ruff>=0.6"]
        entry: ruff check --fix --force-exclude
        types_or: [python, pyi]
        require_serial: true
      - id: ruff-format
        name: ruff format
        language: python
        additional_dependencies: ["ruff>=0.6"]
        entry: ruff format --force-exclude
        types_or: [python, pyi]
        require_serial: true
      - id: mypy
        name: mypy (tools/typecheck.py)
        language: system
        entry: .venv/bin/python tools/typecheck.py
        types_or: [python, pyi]
        pass_filenames: false
        require_serial: true
