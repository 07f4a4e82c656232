"""The rig link's key file: 64 hex characters, mode 0600 (``load_key``, ``write_key``)."""

from __future__ import annotations

import os
import secrets
import stat
import string
from pathlib import Path

from .frames import KEY_SIZE


class KeyFileError(PermissionError):
    """The key file is missing, malformed, too widely accessible, or (writing) already exists."""


# --- key file -------------------------------------------------------------------------------

_KEY_HEX_CHARS = 2 * KEY_SIZE
_KEY_FILE_MAX_BYTES = 4096


def load_key(path: str | os.PathLike[str]) -> bytes:
    """Read the 32-byte key from a file of 64 hex characters (whitespace around allowed).

    Raises
    ------
    KeyFileError
        The file is missing or not a regular file, is readable or writable by group or others
        (``mode & 0o077``; the message names the mode), or does not hold exactly 64 hex
        characters.
    """
    name = os.fspath(path)
    try:
        # O_NONBLOCK: a FIFO in its place must not hang us (refused below as not a regular file)
        fd = os.open(name, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except FileNotFoundError as e:
        raise KeyFileError(f"rig link key file {name} does not exist") from e
    except OSError as e:
        raise KeyFileError(f"cannot open rig link key file {name}: {e.strerror}") from e
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise KeyFileError(f"rig link key file {name} is not a regular file")
        mode = stat.S_IMODE(st.st_mode)
        if mode & 0o077:
            raise KeyFileError(
                f"rig link key file {name} has mode {mode:04o}: it is readable or writable by "
                f"group or others; the key must be private (chmod 600 {name})"
            )
        chunks: list[bytes] = []
        size = 0
        while size <= _KEY_FILE_MAX_BYTES:
            chunk = os.read(fd, _KEY_FILE_MAX_BYTES + 1 - size)
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
    finally:
        os.close(fd)
    return _parse_key(name, b"".join(chunks))


def _parse_key(name: str, raw: bytes) -> bytes:
    bad = f"rig link key file {name} must hold {_KEY_HEX_CHARS} hex characters"
    if len(raw) > _KEY_FILE_MAX_BYTES:
        raise KeyFileError(f"{bad}; it has more than {_KEY_FILE_MAX_BYTES} bytes")
    try:
        text = raw.decode("ascii").strip()
    except UnicodeDecodeError as e:
        raise KeyFileError(f"{bad}; it is not ASCII text") from e
    if len(text) != _KEY_HEX_CHARS or any(c not in string.hexdigits for c in text):
        raise KeyFileError(f"{bad} (whitespace around allowed); found {len(text)} characters")
    return bytes.fromhex(text)


def write_key(path: str | os.PathLike[str]) -> bytes:
    """Create a new key file with a random key, mode 0600, and return the key.

    The file is created exclusively (``O_CREAT | O_EXCL``, mode 0600): an existing file, or a
    symbolic link in its place, is never touched.

    Raises
    ------
    KeyFileError
        The file exists (refusing to overwrite a key), or cannot be created.
    """
    name = os.fspath(path)
    key = secrets.token_bytes(KEY_SIZE)
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0)
    try:
        fd = os.open(name, flags, 0o600)
    except FileExistsError as e:
        raise KeyFileError(f"rig link key file {name} exists; refusing to overwrite it") from e
    except OSError as e:
        raise KeyFileError(f"cannot create rig link key file {name}: {e.strerror}") from e
    try:
        os.fchmod(fd, 0o600)  # our new file: exactly 0600 whatever the umask
        data = (key.hex() + "\n").encode("ascii")
        while data:
            data = data[os.write(fd, data) :]
        os.fsync(fd)
    except BaseException:
        os.close(fd)
        Path(name).unlink()
        raise
    os.close(fd)
    return key
