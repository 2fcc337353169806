"""Inputs: study definition files (``study/``, one module per section), ring-bender catalogs and
calibration data files, read and checked into the physics layer's parameter dataclasses."""
