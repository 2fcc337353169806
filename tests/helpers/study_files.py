"""Study and catalog files written for a test."""

from __future__ import annotations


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
