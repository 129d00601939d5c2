"""Patient-parameter identification of seed 003 (``003_3819591f1792dd56.txt``).

Pure computation: records in, :class:`~backend.identification.result.IdentificationResult`
out.  ``fit_pooled`` (several configurations, shared K, C, J), ``fit_single``,
``fit_foot_model`` (eq. 1), ``simulate_record`` (a known truth), and the
protocol's ``design_excitation``, ``DisplacementGuard`` and
``suggest_next_configuration``.  The CLI is ``rehab identify``.
"""

from backend.identification.pem import (
    IdentificationError,
    fit_foot_model,
    fit_foot_models_by_configuration,
    fit_pooled,
    fit_single,
)
from backend.identification.protocol import (
    DisplacementGuard,
    design_excitation,
    first_unsafe_sample,
    suggest_next_configuration,
)
from backend.identification.records import Configuration, Record, RecordError, parse_configuration, read_record_csv
from backend.identification.result import IdentificationResult, ParameterEstimate
from backend.identification.simulation import NoiseSpec, simulate_record
from backend.identification.subject import TABLE2_SUBJECT, Subject, SubjectError, load_subject, subject_from_dict

__all__ = [
    "IdentificationError",
    "fit_pooled",
    "fit_single",
    "fit_foot_model",
    "fit_foot_models_by_configuration",
    "DisplacementGuard",
    "design_excitation",
    "first_unsafe_sample",
    "suggest_next_configuration",
    "Configuration",
    "Record",
    "RecordError",
    "parse_configuration",
    "read_record_csv",
    "IdentificationResult",
    "ParameterEstimate",
    "NoiseSpec",
    "simulate_record",
    "TABLE2_SUBJECT",
    "Subject",
    "SubjectError",
    "load_subject",
    "subject_from_dict",
]
