"""Study and catalog files written for a test."""

from __future__ import annotations

#: two benders on a small grid, the two best designs confirmed: the design space and ranking
#: sections the small pipeline studies share (each adds its tests, requirements and settings)
SMALL_GRID = """
[design_space]
A_r0 = { min = "0.08 mm^2", max = "0.2 mm^2", n = 13 }
d = { min = "0.6 mm", max = "1.2 mm", n = 13 }
benders = ["CMBR05", "CMBR08"]
[ranking]
top_k = 2
"""


#: a small study whose one design is tuned ([tuning] auto, a short budget) and banded (two
#: samples): the tuning, the simulations and the bands of a run in seconds
SMALL_AUTO = """
[study]
name = "small_auto"
[design_space]
A_r0 = { min = "0.08 mm^2", max = "0.2 mm^2", n = 7 }
d = { min = "0.8 mm", max = "1.2 mm", n = 5 }
benders = ["CMBR08"]
[ranking]
top_k = 1
[tests]
steps = ["0.5 mm"]
sines = []
step_repeats = 1
[tuning]
max_simulations = 20
scan = 8
[unknowns]
samples = 2
robust = true
"""


def write(tmp_path, text, name="s.toml"):
    """``text`` written to tmp_path/name; its path."""
    p = tmp_path / name
    p.write_text(text)
    return p


def load(tmp_path, text, name="s"):
    """A study named ``name`` with the sections of ``text``, written to tmp_path/name.toml and
    loaded."""
    import explorer

    p = tmp_path / f"{name}.toml"
    p.write_text(f'[study]\nname = "{name}"\n' + text)
    return explorer.load_study(p)
