# The lint and type checks of .ci/run, with the versions pinned in pyproject.toml (the
# `test` extra): run from the project's venv (.venv, made by the README's set-up), so
# pre-commit and CI agree. `pip install pre-commit && pre-commit install`; the tests
# stay in .ci/run (see the README for the lanes).
repos:
  - repo: local
    hooks:
      - id: ruff-check
        name: ruff check
        entry: .venv/bin/ruff check
        language: system
        types_or: [python, pyi]
        require_serial: true
      - id: ruff-format
        name: ruff format --check
        entry: .venv/bin/ruff format --check
        language: system
        types_or: [python, pyi]
        require_serial: true
      - id: mypy
        name: mypy (the packages in pyproject.toml, Python 3.10)
        entry: .venv/bin/mypy
        language: system
        types_or: [python, pyi]
        pass_filenames: false
        require_serial: true
