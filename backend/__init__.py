"""The rehab console's backend: records, sessions, identification and analyses over FastAPI."""

import hardware  # noqa: F401  (first: one BLAS thread per process, see hardware/__init__.py)
