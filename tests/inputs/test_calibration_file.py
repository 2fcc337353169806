"""Calibration files (explorer.inputs.calibration_file): the loader names file, row, column,
value and what is allowed."""

from __future__ import annotations

import pytest

from explorer.core.errors import StudyError
from explorer.inputs.calibration_file import calibration_from_dict

# ---- the loader: file, row, column, value, what is allowed --------------------------------


def _base(**over):
    d = {
        "design": {"A_r0": "0.1 mm^2", "d": "1 mm", "bender": "CMBR08"},
        "fit": {"parameters": ["filter_coefficient"]},
        "test": [{"name": "s1", "step": "1 mm"}],
        "metric": [{"test": "s1", "metric": "rise_time_ms", "value": 5.5, "uncertainty": 0.2}],
    }
    d.update(over)
    return d


@pytest.mark.parametrize(
    "change, message",
    [
        ({"fit": {"parameters": ["filter_coeficient"]}}, "did you mean 'filter_coefficient'"),
        # the key checks of every table are the study file's (one check for both file kinds)
        (
            {"fit": {"parameters": ["xi"], "bonds": {}}},
            "[fit]: unknown key 'bonds'; did you mean 'bounds'?; allowed: parameters,",
        ),
        (
            {"fit": {"parameters": ["xi"], "bounds": {"xi": {"mn": 1.2}}}},
            "[fit.bounds.xi]: unknown key 'mn'; did you mean 'min'?; allowed: min, max",
        ),
        ({"design": "CMBR08"}, "[design] must be a table of keys, not 'CMBR08'"),
        ({"desing": {}}, "unknown key 'desing'; did you mean 'design'?"),
        (
            {"fit": {"parameters": ["xi"], "starts": 0}},
            "[fit].starts: 0; must be a whole number from 1 to 64",
        ),
        ({"fit": {"parameters": ["xi"], "holdout": ["s1"]}}, "leaves no measured test to fit"),
        (
            {"fit": {"parameters": ["xi"], "bounds": {"xi": {"min": 1.6, "max": 1.5}}}},
            "min 1.6 must be below max 1.5",
        ),
        ({"design": {"A_r0": "0.1 mm^2", "d": "1 mm", "bender": "CMBR09"}}, "unknown bender 'CMBR09'"),
        ({"test": [{"name": "s1", "step": "2 mm"}]}, "within the spool stroke 1 mm"),
        ({"test": [{"name": "s1", "sine": "50 Hz", "step": "1 mm"}]}, "exactly one of 'step'"),
        (
            {"metric": [{"test": "s1", "metric": "rise_time", "value": 5.5, "uncertainty": 0.2}]},
            "metric 'rise_time' is not one a step test reports",
        ),
        (
            {"metric": [{"test": "s2", "metric": "rise_time_ms", "value": 5.5, "uncertainty": 0.2}]},
            "test 's2'",
        ),
        (
            {"metric": [{"test": "s1", "metric": "rise_time_ms", "value": 5.5, "uncertainty": 0}]},
            "must be > 0",
        ),
        (
            {"metric": [{"test": "s1", "metric": "rise_time_ms", "value": float("nan"), "uncertainty": 1}]},
            "must be a finite number",
        ),
    ],
)
def test_bad_calibration_tables_name_what_is_wrong(study, change, message):
    with pytest.raises(StudyError) as exc:
        calibration_from_dict(_base(**change), study, where="cal.toml")
    assert message in str(exc.value)
    assert str(exc.value).startswith("cal.toml")


def test_bad_history_and_metrics_files_name_file_row_and_column(study, tmp_path):
    (tmp_path / "h.csv").write_text("t_ms,X_mm\n0,0\n1,abc\n")
    t = {"name": "s1", "step": "1 mm", "history": "h.csv", "uncertainty": {"X_mm": "5 um"}}
    with pytest.raises(StudyError, match=r"h\.csv, row 3, column 'X_mm': 'abc' is not a number"):
        calibration_from_dict(_base(test=[t]), study, where="cal.toml", base=tmp_path)
    (tmp_path / "h.csv").write_text("t_ms,X_mm,X_rf_mm\n0,0,0\n1,0.1,0\n")
    with pytest.raises(StudyError, match=r"unknown column 'X_rf_mm'.*X_ref_mm"):
        calibration_from_dict(_base(test=[t]), study, where="cal.toml", base=tmp_path)
    # a set point that is not the test's: the file belongs to another test
    (tmp_path / "h.csv").write_text("t_ms,X_ref_mm,X_mm\n" + "".join(f"{i},0.5,0.5\n" for i in range(1, 10)))
    with pytest.raises(StudyError, match=r"set point 0.5 mm .* demands 1 mm"):
        calibration_from_dict(_base(test=[t]), study, where="cal.toml", base=tmp_path)
    (tmp_path / "m.csv").write_text("test,metric,value,uncertainty\ns1,rise_time_ms,5.5,x\n")
    with pytest.raises(StudyError, match=r"m\.csv, row 2, column 'uncertainty'"):
        calibration_from_dict(
            _base(metric=[], metrics={"file": "m.csv"}), study, where="cal.toml", base=tmp_path
        )
