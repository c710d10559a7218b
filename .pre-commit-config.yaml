# The lint and type checks of .ci/run, with the versions pinned in pyproject.toml (the
# `test` extra): run from the project's venv (.venv, made by the README's set-up), so
# pre-commit and CI agree. `pip install pre-commit && pre-commit install`. The test
# lanes are manual hooks (too slow for every commit):
# `pre-commit run --hook-stage manual --all-files` runs everything .ci/run runs but the
# fresh venvs (the core lanes on Python 3.10 and 3.13 need them: `bash .ci/run`).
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
      - id: pytest
        name: pytest (the default lane)
        entry: env ACNOMDP_REQUIRE_SANDBOX=1 .venv/bin/python -m pytest
        language: system
        pass_filenames: false
        always_run: true
        stages: [manual]
      - id: pytest-integration
        name: pytest -m integration
        entry: env ACNOMDP_REQUIRE_SANDBOX=1 .venv/bin/python -m pytest -m integration
        language: system
        pass_filenames: false
        always_run: true
        stages: [manual]
