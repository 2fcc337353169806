"""Where the repository and its shipped studies are."""

from __future__ import annotations

from pathlib import Path

#: the repository's root (tests/helpers/paths.py -> ../..)
ROOT = Path(__file__).resolve().parents[2]
#: the paper's study, Tamburrano et al., Energies 2020, 13, 2267
PAPER = ROOT / "studies" / "paper.toml"
#: the 8 mm / 280 bar study
LARGE_SPOOL = ROOT / "studies" / "large_spool.toml"
