"""Password hashing with Argon2id (pwdlib's recommended parameters)."""

from __future__ import annotations

from pwdlib import PasswordHash

__all__ = ["hash_password", "verify_password", "MIN_PASSWORD_LENGTH"]

MIN_PASSWORD_LENGTH = 10
_hasher = PasswordHash.recommended()
# Verifying against this when the user does not exist costs the same time as a
# real check, so response times do not tell which usernames exist.
_DUMMY_HASH = _hasher.hash("not-a-real-password-0")


def hash_password(password: str) -> str:
    if len(password) < MIN_PASSWORD_LENGTH:
        raise ValueError(f"password must have at least {MIN_PASSWORD_LENGTH} characters")
    return _hasher.hash(password)


def verify_password(password: str, password_hash: str | None) -> bool:
    """True if ``password`` matches; runs a full Argon2 check even without a hash."""
    if password_hash is None:
        _hasher.verify(password, _DUMMY_HASH)
        return False
    try:
        return _hasher.verify(password, password_hash)
    except Exception:  # a malformed stored hash is a failed login, not a server error
        return False
