"""Where sensorbot's own files are: its config tree and its embedded data, found through the package.

Both are package resources (``sensorbot.conf`` is the top-level ``conf/`` folder of the source tree,
mapped into the package by ``setup.py``), so they are found the same way in a wheel install and in an
editable checkout.
"""

import os
import secrets
from importlib.resources import files
from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parent
DATA_DIR = PACKAGE_DIR / "data"
CONF_DIR = Path(str(files("sensorbot.conf")))


def repo_root() -> Path | None:
    """The source checkout holding ``pyproject.toml`` and ``conf/`` when sensorbot is installed editable.

    Only user inputs are looked up there (the examples' repo-relative data paths); sensorbot's own files
    are package resources.
    """
    candidate = PACKAGE_DIR.parents[1]
    if (candidate / "pyproject.toml").is_file() and (candidate / "conf").is_dir():
        return candidate
    return None


def resolve_input(path: str | Path) -> Path:
    """An input path as given: absolute, else relative to the checkout (if any) where it exists, else the cwd.

    ``conf/...`` paths (files shipped beside the YAML, e.g. a tool's ROM) also resolve inside the
    installed config package, so the built-in configs that name them work from a wheel.
    """
    p = Path(path).expanduser()
    if p.is_absolute():
        return p
    root = repo_root()
    candidates = ([root / p] if root else []) + [Path.cwd() / p]
    if p.parts[:1] == ("conf",):
        candidates.append(CONF_DIR.joinpath(*p.parts[1:]))
    return next((c for c in candidates if c.exists()), candidates[0])


def staged_file(target: Path) -> tuple[int, Path]:
    """A new empty file beside ``target``, for a write that ends in a rename onto it: its descriptor (open for
    writing) and path. It gets the permissions a plain ``open`` gives (0666 less the umask), not the private
    0600 of :mod:`tempfile`'s files, so that the renamed file is as readable to the lab as any other it writes."""
    while True:
        staged = target.with_name(f".{target.name}.{secrets.token_hex(6)}.tmp")
        try:
            return os.open(staged, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0), 0o666), staged
        except FileExistsError:
            continue


def write_atomic(path: Path, text: str) -> None:
    """Replace the file ``path`` by ``text`` (UTF-8) whole or not at all: written and synced beside it
    (:func:`staged_file`), then renamed onto it, so that a killed writer leaves the old file, never half a new
    one, and concurrent writers leave one of theirs."""
    handle, staged = staged_file(path)
    try:
        with os.fdopen(handle, "w", encoding="utf-8") as file:
            file.write(text)
            file.flush()
            os.fsync(file.fileno())
        os.replace(staged, path)
    except BaseException:
        staged.unlink(missing_ok=True)
        raise
