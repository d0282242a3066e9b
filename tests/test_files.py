"""Atomic writes: the whole file or the old one, with the mode a plain ``open`` gives."""

import os
import stat

import pytest

from cameo_mcmc.files import atomic_write


@pytest.mark.parametrize("umask", [0o022, 0o077, 0o002])
def test_written_files_take_the_users_umask(tmp_path, umask):
    """A report or samples file the CLI writes is readable as the user's umask says (mkstemp's
    0600 kept a report meant to be shared from the user's group); durable writes too."""
    old = os.umask(umask)
    try:
        for durable in (False, True):
            path = atomic_write(tmp_path / f"r{durable}.html", lambda tmp: open(tmp, "w").write("x"), ".html",
                                durable=durable)
            plain = tmp_path / f"plain{durable}"
            plain.write_text("x")
            assert stat.S_IMODE(os.stat(path).st_mode) == stat.S_IMODE(os.stat(plain).st_mode) == 0o666 & ~umask
    finally:
        os.umask(old)


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path):
    target = tmp_path / "s.nc"
    target.write_text("old")

    def broken(tmp):
        open(tmp, "w").write("half")
        raise OSError("disk full")

    with pytest.raises(OSError):
        atomic_write(target, broken, ".nc", durable=True)
    assert target.read_text() == "old" and os.listdir(tmp_path) == ["s.nc"]
