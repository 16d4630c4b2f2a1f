# pre-commit install  (then ruff runs on the staged files at each commit; the settings are
# ruff.toml's, the same as make lint's)
repos:
  - repo: https://github.com/astral-sh/ruff-pre-commit
    rev: v0.17.8  # requirements.txt's ruff
    hooks:
      - id: ruff
        args: [--no-fix]
