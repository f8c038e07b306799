"""pamdash's application layer: the ``pamdash`` command line, the FastAPI server, storage,
telemetry, reports and the 3D view."""
