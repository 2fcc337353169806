"""Input files (explorer.core.io.read_text_file): only small regular UTF-8 files are read."""

from __future__ import annotations

import os

import pytest

from explorer.core.errors import StudyError
from explorer.core.io import read_text_file


def test_input_files_must_be_regular_files(tmp_path):
    with pytest.raises(StudyError, match="is a directory"):
        read_text_file(tmp_path, what="metrics file", limit=100)
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    with pytest.raises(StudyError, match="is a FIFO"):
        read_text_file(fifo, what="metrics file", limit=100)
    with pytest.raises(StudyError, match="under /proc"):
        read_text_file("/proc/self/environ", what="metrics file", limit=100)
    big = tmp_path / "big.csv"
    big.write_text("x" * 200)
    with pytest.raises(StudyError, match="at most 100 bytes"):
        read_text_file(big, what="metrics file", limit=100)
    bom = tmp_path / "bom.csv"
    bom.write_bytes(b"\xef\xbb\xbftest\n")
    assert read_text_file(bom, what="metrics file", limit=100) == "test\n"
