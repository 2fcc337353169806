"""Ring-bender catalogs (explorer.inputs.catalog): bad catalogs name file, row, column and value;
pseudo-files, FIFOs, directories, large and binary files are refused without echoing them; a BOM
is accepted; the bundled catalog comes from the package."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest
from helpers.study_files import write

import explorer
from explorer.core.errors import CatalogError

CATALOG_HEADER = "model,L_max_um,F_b_max_N,k_rb_N_per_um\n"


@pytest.mark.parametrize(
    "body, fragments",
    [
        ("model,L_max_um,F_b_max_N\nA,10,10\n", ["missing column 'k_rb_N_per_um'"]),
        (CATALOG_HEADER + "A,-10,10,0.3\n", ["row 2", "'L_max_um'", "'-10'", "> 0"]),
        (CATALOG_HEADER + "A,10,10,0.3\nA,20,10,0.3\n", ["row 3", "duplicate model 'A'", "row 2"]),
        (CATALOG_HEADER + "A,10,ten,0.3\n", ["row 2", "'F_b_max_N'", "'ten' is not a number"]),
        (CATALOG_HEADER + "A,10,10\n", ["row 2", "3 cells"]),
        (CATALOG_HEADER, ["no bender rows"]),
    ],
)
def test_bad_catalogs(tmp_path, body, fragments):
    c = write(tmp_path, body, "benders.csv")
    with pytest.raises(CatalogError) as exc:
        explorer.load_catalog(c)
    msg = str(exc.value)
    assert str(c) in msg
    for f in fragments:
        assert f in msg, (f, msg)


def test_study_names_its_catalog_relative_to_itself(tmp_path):
    from explorer.cli import resolved_study_json

    write(tmp_path, CATALOG_HEADER + "MINE,150,45,0.30\n", "benders.csv")
    s = explorer.load_study(write(tmp_path, '[design_space]\ncatalog = "benders.csv"\nbenders = ["MINE"]\n'))
    assert s.benders.names == ["MINE"] and s.benders["MINE"].k_rb == pytest.approx(0.30e6)
    # the resolved study names the catalog absolutely: it reruns from another directory
    other = tmp_path / "out"
    other.mkdir()
    (other / "study.json").write_text(resolved_study_json(s))
    assert explorer.load_study(other / "study.json").content_hash() == s.content_hash()
    bad = write(tmp_path, '[design_space]\ncatalog = "missing.csv"\n', "t.toml")
    with pytest.raises(CatalogError, match="missing.csv"):
        explorer.load_study(bad)


def test_bundled_catalog_comes_from_the_package():
    """The default catalog loads through the package (so from an installed wheel too)."""
    from explorer.inputs.catalog import default_catalog_path

    cat = explorer.load_catalog()
    assert cat.names == ["CMBR02", "CMBR03", "CMBR04", "CMBR05", "CMBR07", "CMBR08"]
    assert cat["CMBR08"].k_rb == pytest.approx(0.34e6) and cat["CMBR08"].K_dv == pytest.approx(0.39)
    assert default_catalog_path().is_file()


# --- defects 12, 15: catalogs ---------------------------------------------------------------


def _catalog_error(path) -> str:
    with pytest.raises(CatalogError) as exc:
        explorer.load_catalog(path)
    msg = str(exc.value)
    assert "\n" not in msg and len(msg) < 400, msg
    return msg


@pytest.mark.parametrize(
    "path, fragment",
    [
        ("/proc/self/environ", "under /proc"),
        ("/dev/zero", "under /dev"),
        ("/proc/self/status", "under /proc"),
    ],
)
def test_catalog_refuses_pseudo_files(path, fragment):
    """Defect 12: /proc/self/environ printed the whole environment, /dev/zero read until memory
    ran out; both are refused before any byte is read."""
    if not os.path.exists(path):
        pytest.skip(f"{path} does not exist here")
    msg = _catalog_error(path)
    assert fragment in msg and "regular" in msg
    if "environ" in path:
        for key, value in os.environ.items():
            if len(value) > 6:
                assert value not in msg


def test_catalog_does_not_echo_a_file(tmp_path):
    """Defect 12: ``catalog = "/etc/passwd"`` printed its first line; only a short printable
    prefix of the header is quoted (a stand-in file here)."""
    secret = "root:x:0:0:secret-token-0123456789abcdef:/root:/bin/bash"
    p = tmp_path / "passwd"
    p.write_text(secret + "\n" + "daemon:x:1:1\n")
    msg = _catalog_error(p)
    assert "missing column 'model'" in msg
    assert "secret-token-0123456789abcdef" not in msg and "daemon" not in msg


def test_catalog_refuses_a_fifo(tmp_path):
    """Defect 12: a FIFO hung the loader; it is refused without blocking (subprocess, time limit)."""
    fifo = tmp_path / "benders.csv"
    os.mkfifo(fifo)
    code = (
        "import sys, explorer\n"
        "try:\n    explorer.load_catalog(sys.argv[1])\n"
        "except explorer.CatalogError as e:\n    print(e)\n"
    )
    out = subprocess.run([sys.executable, "-c", code, str(fifo)], capture_output=True, text=True, timeout=60)
    assert "is a FIFO" in out.stdout, out.stderr


def test_catalog_refuses_directories_large_and_binary_files(tmp_path):
    """Defect 12: only a small regular UTF-8 file is a catalog."""
    assert "is a directory" in _catalog_error(tmp_path)
    big = tmp_path / "big.csv"
    big.write_bytes(b"model," + b"x" * (2 << 20))
    assert "at most" in _catalog_error(big)
    binary = tmp_path / "bin.csv"
    binary.write_bytes(b"\xff\xfe\x00m\x00o\x00d\x00e\x00l")
    assert "not UTF-8" in _catalog_error(binary)
    nul = tmp_path / "nul.csv"
    nul.write_bytes(b"model,L_max_um\x00,F_b_max_N\n")
    msg = _catalog_error(nul)
    assert "\x00" not in msg


def test_study_catalog_path_to_a_pseudo_file(tmp_path):
    """Defect 12 through a study file: the study names the catalog; the message names both."""
    p = tmp_path / "s.toml"
    p.write_text('[design_space]\ncatalog = "/proc/self/environ"\n')
    with pytest.raises(CatalogError) as exc:
        explorer.load_study(p)
    assert "/proc" in str(exc.value) and "PATH=" not in str(exc.value)


def test_catalog_with_a_bom(tmp_path):
    """Defect 15: a UTF-8 BOM gave "missing column 'model'"; it is accepted."""
    p = tmp_path / "benders.csv"
    p.write_bytes(b"\xef\xbb\xbf" + (CATALOG_HEADER + "MINE,150,45,0.30\n").encode())
    cat = explorer.load_catalog(p)
    assert cat.names == ["MINE"] and cat["MINE"].k_rb == pytest.approx(0.30e6)


@pytest.mark.parametrize(
    "body, fragments",
    [
        (
            "model,L_max_um,F_b_max_N,k_rb_N_per_um,V_max_v\nA,10,10,0.3,100\n",
            ["row 1", "unknown column 'V_max_v'", "did you mean 'V_max_V'"],
        ),
        (
            "model,L_max_um,F_b_max_N,k_rb_N_per_um,heigth_mm\nA,10,10,0.3,1\n",
            ["unknown column 'heigth_mm'", "'height_mm'"],
        ),
        (
            "model,L_max_um,F_b_max_N,k_rb_N_per_um,L_max_um\nA,10,10,0.3,20\n",
            ["row 1", "column 'L_max_um' appears twice"],
        ),
        (CATALOG_HEADER + "A,1e400,10,0.3\n", ["row 2", "'L_max_um'", "'1e400'", "must be finite"]),
        (CATALOG_HEADER + "A,10,nan,0.3\n", ["row 2", "'F_b_max_N'", "'nan'", "must be finite"]),
        (CATALOG_HEADER + "A,10,10,inf\n", ["row 2", "'k_rb_N_per_um'", "must be finite"]),
    ],
)
def test_catalog_columns_and_cells(tmp_path, body, fragments):
    """Defect 15: an optional column's typo was ignored, a duplicated column took the last
    value, 1e400 and nan got "must be > 0"."""
    p = tmp_path / "benders.csv"
    p.write_text(body)
    msg = _catalog_error(p)
    assert str(p) in msg
    for f in fragments:
        assert f in msg, (f, msg)


def test_source_column_is_known(tmp_path):
    """The documented text column ``source`` (catalog/README.md) is not an unknown column."""
    p = tmp_path / "benders.csv"
    p.write_text('model,L_max_um,F_b_max_N,k_rb_N_per_um,source\nA,10,10,0.3,"a, datasheet"\n')
    assert explorer.load_catalog(p).names == ["A"]
