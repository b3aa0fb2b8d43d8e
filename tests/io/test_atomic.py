"""A folder written atomically: all of it at its name, or nothing there."""

import pytest

from rapnet.io import atomic_folder


def test_a_folder_appears_whole_and_only_when_its_block_ends(tmp_path):
    final, staging = tmp_path / "000000", tmp_path / ".partial" / "000000.1"
    staging.mkdir(parents=True)
    (staging / "stale.txt").write_text("from a run that stopped")
    with atomic_folder(final, staging) as tmp:
        assert tmp == staging and list(tmp.iterdir()) == []   # the stale staging folder is cleared
        (tmp / "a.txt").write_text("a")
        assert not final.exists()
    assert (final / "a.txt").read_text() == "a" and not staging.exists()


def test_an_error_leaves_nothing_and_a_folder_finished_first_is_kept(tmp_path):
    final, staging = tmp_path / "000000", tmp_path / ".000000.tmp"
    with pytest.raises(RuntimeError):
        with atomic_folder(final, staging) as tmp:
            (tmp / "a.txt").write_text("half")
            raise RuntimeError("disk full")
    assert not final.exists() and not staging.exists()
    final.mkdir()
    (final / "a.txt").write_text("theirs")
    with atomic_folder(final, staging) as tmp:
        (tmp / "a.txt").write_text("ours")
    assert (final / "a.txt").read_text() == "theirs" and not staging.exists()
