"""Section [execution] (explorer.inputs.study.execution): schedulers."""

from __future__ import annotations

import pytest

import explorer
from explorer.core.errors import StudyError


@pytest.mark.parametrize(
    "extra, fragments",
    [
        ('[execution]\nscheduler = "not a url"\n', ["[execution].scheduler", "'not a url'", "tcp://"]),
        ('[execution]\nscheduler = "tcp://10.0.0.5:99999"\n', ["port 1-65535"]),
        (
            '[execution]\nbackend = "loky"\nscheduler = "tcp://10.0.0.5:8786"\n',
            ["only with backend = 'dask'"],
        ),
    ],
)
def test_bad_schedulers_in_a_study(tmp_path, extra, fragments, one_step_study_file):
    """Defect 6: a malformed address was a ValueError traceback; with backend = "loky" a
    scheduler was silently ignored."""
    with pytest.raises(StudyError) as exc:
        explorer.load_study(one_step_study_file(extra))
    for f in fragments:
        assert f in str(exc.value), (f, str(exc.value))
