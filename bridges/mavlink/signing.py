"""The MAVLink 2 signing key of a served vehicle (https://mavlink.io/en/guide/message_signing.html).

``--mavlink-key FILE`` or the environment variable :data:`KEY_ENV` gives the 32-byte secret key:
64 hexadecimal digits, or any other text as a passphrase hashed with SHA-256 (what MAVProxy's
``signing setup PASSPHRASE`` does, so both ends can share a passphrase). With a key the endpoint
signs every frame it sends and refuses every frame that is unsigned or signed with another key
(counted in ``EndpointStats.rx_unsigned_refused``); ``SETUP_SIGNING`` changes the key (signed with
the current one), or, while signing is off, only from this machine.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

KEY_ENV = "QUADSITL_MAVLINK_KEY"


class SigningKeyError(ValueError):
    """A key file or variable that cannot be used; the message names it and says why."""


def key_from_text(text: str, where: str) -> bytes:
    """32 key bytes from 64 hex digits or a passphrase (SHA-256 of its UTF-8 bytes)."""
    t = text.strip()
    if not t:
        raise SigningKeyError(f"{where}: the signing key is empty (64 hex digits or a passphrase)")
    if len(t) == 64:
        try:
            return bytes.fromhex(t)
        except ValueError:
            pass
    return hashlib.sha256(t.encode("utf-8")).digest()


def load_key(path: str | None = None, environ: dict[str, str] | None = None) -> bytes | None:
    """The key from ``path`` (first) or ``$QUADSITL_MAVLINK_KEY``; None when neither is given."""
    env = os.environ if environ is None else environ
    if path:
        try:
            text = Path(path).read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise SigningKeyError(f"--mavlink-key {path}: cannot read it ({exc})") from exc
        return key_from_text(text, f"--mavlink-key {path}")
    if env.get(KEY_ENV):
        return key_from_text(env[KEY_ENV], f"${KEY_ENV}")
    return None
