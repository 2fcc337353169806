"""Section [design_space] (explorer.inputs.study.design_space): benders named from the catalog."""

import pytest
from helpers.study_files import write

import explorer
from explorer.core.errors import CatalogError


def test_unknown_bender_lists_known(tmp_path):
    p = write(tmp_path, '[design_space]\nbenders = ["CMBR08", "CMBR06"]\n')
    with pytest.raises(CatalogError) as exc:
        explorer.load_study(p)
    msg = str(exc.value)
    assert "'CMBR06'" in msg and "[design_space].benders" in msg and "CMBR08" in msg and str(p) in msg
