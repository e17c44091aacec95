"""Exception types raised by objao.

Every error that objao raises on bad input is a subclass of a built-in
exception (``ValueError``, ``TypeError``, ``FileNotFoundError``), so callers
can catch either the specific objao type or the built-in one.
"""


class ObjaoError(Exception):
    """Base class of objao's own errors."""


class InvalidMeshError(ObjaoError, ValueError):
    """Vertices, faces or normals that objao cannot work with."""


class InvalidOptionError(ObjaoError, ValueError):
    """An option with a value outside its documented range."""


class BackendUnavailableError(ObjaoError, ImportError):
    """An optional back end (such as Embree through embreex) is not installed."""


class MeshFileError(ObjaoError, ValueError):
    """A file that could not be read as a mesh or written."""


class BatchError(MeshFileError):
    """Some files of a batch failed; every other one was baked and written.

    Raised by :func:`objao.bake_files` once the whole batch has run (as
    ``make -k`` does), naming each failed file and why.

    Attributes
    ----------
    records : list of dict
        Every file's record, in input order; a failed file's has ``error``
        (the reason) and ``error_type`` set, a written one's ``error`` None.
    failed, succeeded : list of dict
        The records of the files that failed, and of those written.
    """

    def __init__(self, records):
        self.records = list(records)
        failed = self.failed
        reasons = "; ".join(f"{r['input']}: {r['error']}" for r in failed)
        super().__init__(f"{len(failed)} of {len(self.records)} files failed "
                         f"({len(self.succeeded)} written): {reasons}")

    @property
    def failed(self):
        return [r for r in self.records if r.get("error")]

    @property
    def succeeded(self):
        return [r for r in self.records if not r.get("error")]

    def __reduce__(self):  # picklable, as a worker's exceptions must be
        return type(self), (self.records,)
