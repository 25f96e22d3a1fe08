"""Errors: one line naming the file and HDF5 path, the same after crossing to another process."""

import pickle

from gem3d.dataset.errors import GemFileError, first_line


def test_a_file_error_pickles_by_its_parts():
    """A build's worker process sends its errors back pickled: the parent gets the same one."""
    for err in (GemFileError("db.h5", "no space", "/videos/V"), GemFileError("scans/F001", "bad")):
        back = pickle.loads(pickle.dumps(err))
        assert type(back) is GemFileError and str(back) == str(err)
        assert (back.file, back.reason, back.path) == (err.file, err.reason, err.path)
    assert str(back) == "scans/F001: bad" and first_line(back) == "scans/F001: bad"
