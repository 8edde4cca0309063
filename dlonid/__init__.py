"""dlonid: offline system identification of deformable linear object networks (DLONs)."""

__version__ = "0.1.0"
