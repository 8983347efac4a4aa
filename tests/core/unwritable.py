"""A folder made unwritable for a test, even for root (who ignores modes): shared by the test tiers."""

import contextlib
import shutil
import subprocess

import pytest

__all__ = ["read_only"]


@contextlib.contextmanager
def read_only(folder):
    """``folder`` made unwritable: by its mode, or for root (who ignores modes) immutable with chattr."""
    folder.chmod(0o555)
    immutable = False
    try:
        probe = folder / ".probe"
        try:
            probe.write_text("")
        except OSError:
            pass
        else:
            probe.unlink()
            if shutil.which("chattr") is None or subprocess.run(["chattr", "+i", str(folder)]).returncode:
                pytest.skip("cannot make a folder unwritable here")
            immutable = True
        yield folder
    finally:
        if immutable:
            subprocess.run(["chattr", "-i", str(folder)])
        folder.chmod(0o755)
