# Runs `make lint` (ruff check + ruff format --check over robodance, tests, bench, tools) before
# every commit that touches Python. Set up once: `make setup`, then `pip install pre-commit` and
# `pre-commit install`. A local hook with no downloads: it runs the venv's ruff, the version
# requirements.lock pins, so it says what `make lint` and CI say. `make test` still runs the rest
# (mypy --strict, pytest, firmware tests).
repos:
  - repo: local
    hooks:
      - id: make-lint
        name: make lint (ruff check, ruff format --check)
        entry: make lint
        language: system
        types_or: [python, pyi]
        pass_filenames: false
        require_serial: true
