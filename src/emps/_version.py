"""The version of emps (the package's ``__version__``; the run folder's ``emps_version``)."""

__version__ = "0.1.0"
