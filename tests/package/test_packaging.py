"""The wheel holds every package: pyproject.toml lists each one by name (the bundled catalog is a
package of its own, mapped from catalog/, which setuptools' discovery does not see)."""

import tomllib

from helpers.paths import ROOT


def test_every_package_is_listed_and_every_listed_package_exists():
    conf = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["tool"]["setuptools"]
    listed = set(conf["packages"])
    found = {".".join(p.parent.relative_to(ROOT).parts) for p in (ROOT / "explorer").rglob("__init__.py")}
    assert found - listed == set(), "packages missing from pyproject's [tool.setuptools] packages"
    mapped = {name: ROOT / folder for name, folder in conf["package-dir"].items()}
    assert all(name in found or name in mapped for name in listed)
    assert (mapped["explorer._catalog"] / "noliac_cmbr.csv").is_file()
