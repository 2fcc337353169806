"""One design through the simplified model (explorer.analysis.designs.point, explorer.evaluate):
bad design values are refused."""

import pytest

import explorer
from explorer.core.errors import StudyError


def test_bad_design_values_in_the_api():
    study = explorer.default_study()
    for kw in ({"d": "-1 mm"}, {"d": 0.0}, {"A_r0": "0 mm^2"}, {"x0": "-1 um"}):
        args = {"A_r0": "0.1 mm^2", "d": "1 mm", "bender": "CMBR08", **kw}
        with pytest.raises(StudyError, match="must be|not a plausible"):
            explorer.evaluate(study, **args)
