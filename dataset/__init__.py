"""gem3d database library: schema, validation, reading, writing, curation, publishing.

It knows HDF5 and the schema in `gem3d.schemas`, nothing of faces or manifolds.

>>> from gem3d import dataset
>>> with dataset.create("db.h5", "database") as out:       # doctest: +SKIP
...     out.add_subject("S01", sex="female")
>>> with dataset.open_file("db.h5") as db:                 # doctest: +SKIP
...     db.videos_frame()
"""

from .content_id import compute_content_id
from .errors import GemFileError, Issue, Severity
from .reader import GemFile, LazyArray, Node, Video, open_file
from .schema import EXPRESSIONS, Schema, current_schema
from .validate import validate, validate_isolated
from .writer import FileWriter, VideoWriter, create

__all__ = [
    "EXPRESSIONS",
    "FileWriter",
    "GemFile",
    "GemFileError",
    "Issue",
    "LazyArray",
    "Node",
    "Schema",
    "Severity",
    "Video",
    "VideoWriter",
    "compute_content_id",
    "create",
    "current_schema",
    "open_file",
    "validate",
    "validate_isolated",
]
