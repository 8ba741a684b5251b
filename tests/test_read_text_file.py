"""sources.files.read_text_file: the one reader of a source's text files, and its errors naming the file."""

from __future__ import annotations

import pytest

from unidex_core.errors import InputError
from unidex_core.sources.files import read_text_file


def test_text_and_errors_name_the_file(tmp_path):
    (tmp_path / "a.txt").write_text("1 2 3\n", encoding="utf-8")
    assert read_text_file(tmp_path / "a.txt") == "1 2 3\n"
    with pytest.raises(InputError, match=r"b\.csv is missing \(one row per frame\)$"):
        read_text_file(tmp_path / "b.csv", missing="one row per frame")
    with pytest.raises(InputError, match=r"b\.csv is missing$"):
        read_text_file(tmp_path / "b.csv")
    with pytest.raises(InputError, match=r": cannot read \(Is a directory\)"):
        read_text_file(tmp_path)
