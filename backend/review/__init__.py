"""After a session: its clinical summary, and a patient's progress over visits.

:mod:`backend.review.clinical` computes the summary from a recording (pure);
:mod:`backend.review.service` finds, computes and stores it for session rows;
:mod:`backend.review.views` serves ``GET /api/sessions/{id}/clinical-summary``
and ``GET /api/patients/{id}/progress``.
"""
