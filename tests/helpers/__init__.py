"""Helpers shared by the tests (not tests themselves): paths, the command line run in this
process or in a subprocess, the headless-Chromium probe, the fuzzing strategies, a read-only
sandbox and the per-sample yield through the design core.

``tests/`` is on ``sys.path`` (pyproject ``[tool.pytest.ini_options] pythonpath``), so a test
imports ``from helpers.cli import run_explorer``.
"""
