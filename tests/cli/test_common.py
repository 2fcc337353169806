"""What several commands share (explorer.cli.common): the console table fits 120 columns."""

from __future__ import annotations

# ---- item 11: a console summary at most 120 characters wide --------------------------------------


def test_console_table_fits_120_columns_with_long_failure_text():
    import io

    import pandas as pd

    from explorer.cli.common import CONFIRMED_COLUMNS, print_table

    frame = pd.DataFrame(
        {c: [1.23456789, 2.5] for c in CONFIRMED_COLUMNS if c not in ("bender", "source", "confirmed_status")}
    )
    frame["bender"], frame["source"], frame["confirmed_status"] = "CMBR08", "sweep", ["pass", "fail"]
    frame["failed_requirements"] = [
        "",
        "; ".join(f"settling_time_ms_at_0.{i}mm: never settled" for i in range(9)),
    ]
    buf = io.StringIO()
    print_table(frame, CONFIRMED_COLUMNS, file=buf)
    lines = buf.getvalue().splitlines()
    assert max(map(len, lines)) <= 120
    text = buf.getvalue()
    assert all(c in text for c in CONFIRMED_COLUMNS)  # nothing dropped
    assert "settling_time_ms_at_0.8mm: never settled" in text.replace("\n  ", " ")
