"""Session recordings: MCAP files with JSON channels for viewers and the raw frames bit for bit.

:mod:`backend.recording.writer` writes them from the session worker (pure I/O,
no database, no web); :mod:`backend.recording.reader` reads them back, also when
the writer was killed mid-session.
"""

from backend.recording.reader import Recording, RecordingError, open_recording, to_csv
from backend.recording.writer import (
    EVENT_KINDS,
    FORMAT_VERSION,
    RAW_MESSAGE_ENCODING,
    RAW_SCHEMA_PREFIX,
    TOPICS,
    RecorderThread,
    SessionRecorder,
)

__all__ = [
    "EVENT_KINDS",
    "FORMAT_VERSION",
    "RAW_MESSAGE_ENCODING",
    "RAW_SCHEMA_PREFIX",
    "TOPICS",
    "RecorderThread",
    "SessionRecorder",
    "Recording",
    "RecordingError",
    "open_recording",
    "to_csv",
]
