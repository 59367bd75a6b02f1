"""Output paths: never overwrite an input, nor a file that slabtrack did not make.

Every command that writes a file asks :func:`check_output` first. A path is refused (a
one-line :class:`~slabtrack.base.errors.ConfigError`, unless ``force``) when

* it is one of the run's inputs: the config or study file, a file the configuration names
  (an irregularity table or profile), the base config of a study; or
* it exists and was not written by slabtrack (recognised by content: a netCDF file with a
  ``slabtrack_version`` attribute, a PNG written by matplotlib, a CSV with the header of a
  slabtrack table, an HTML/Markdown text that names slabtrack).

Folders that a command fills (``verify -o``, ``plot -o``) may exist; the named files written
inside them are checked one by one.
"""

from __future__ import annotations

from pathlib import Path
from typing import Iterable

from .base.errors import ConfigError

__all__ = ["check_output", "check_output_dir", "made_by_slabtrack", "config_inputs"]

_CSV_HEADERS = (b"variable,statistic,estimate,lo,hi,unit,n,n_failed", b"case,")
_HEAD = 64 * 1024


def _same(a: Path, b: Path) -> bool:
    try:
        return a.resolve() == Path(b).resolve()
    except OSError:
        return False


def made_by_slabtrack(path: Path) -> bool:
    """True if the existing file ``path`` looks like a file slabtrack writes."""
    path = Path(path)
    try:
        with path.open("rb") as fh:
            head = fh.read(_HEAD)
    except OSError:
        return False
    suffix = path.suffix.lower()
    if suffix == ".nc":
        try:
            import h5py

            with h5py.File(path, "r") as f:
                return "slabtrack_version" in f.attrs
        except Exception:  # noqa: BLE001 - not a readable netCDF-4 file: not ours
            return False
    if suffix == ".png":
        return head.startswith(b"\x89PNG") and b"Matplotlib" in head
    if suffix == ".csv":
        return head.lstrip().startswith(_CSV_HEADERS)
    if suffix in (".html", ".htm", ".md"):
        return b"slabtrack" in head
    if suffix == ".toml":  # a [random] table written by `slabtrack fit-bed`
        return head.startswith(b"# [random] table fitted by `slabtrack fit-bed`")
    return False


def check_output(path, inputs: Iterable = (), force: bool = False, option: str = "--output") -> Path:
    """Refuse to write ``path`` over an input or over a file slabtrack did not make.

    Parameters
    ----------
    path : str or Path
        The file to be written.
    inputs : iterable of paths
        The command's input files.
    force : bool
        Allow it anyway (the user's ``--force``).
    option : str
        The command-line option that named ``path`` (for the message).

    Returns
    -------
    pathlib.Path

    Raises
    ------
    ConfigError
        ``option = path: ...`` naming the conflict and ``--force``.
    """
    path = Path(path)
    if path.is_dir():
        raise ConfigError(option, str(path), "is a folder; give a file name")
    if force:
        return path
    for src in inputs:
        if src is not None and _same(path, Path(src)):
            raise ConfigError(option, str(path), "is an input of this command; writing it would destroy it "
                              "(choose another name, or --force)")
    if path.exists() and not made_by_slabtrack(path):
        raise ConfigError(option, str(path), "exists and was not written by slabtrack; refusing to overwrite it "
                          "(choose another name, or --force)")
    return path


def check_output_dir(folder, names: Iterable[str], inputs: Iterable = (), force: bool = False,
                     option: str = "--output") -> Path:
    """:func:`check_output` for the files ``names`` a command writes into ``folder``."""
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise ConfigError(option, str(folder), "exists and is not a folder")
    inputs = list(inputs)
    for name in names:
        check_output(folder / name, inputs, force, option)
    return folder


def config_inputs(config_path, cfg: dict | None = None) -> list[Path]:
    """The input files of a configuration: the file itself and every file it names (the
    embedded tables of :mod:`slabtrack.base.inputfiles`, wherever they sit in the configuration)."""
    from .base.inputfiles import is_embedded

    out = [Path(config_path)] if config_path is not None else []

    def walk(node):
        if is_embedded(node):
            out.append(Path(node["path"]))
        elif isinstance(node, dict):
            for v in node.values():
                walk(v)

    walk(cfg or {})
    return out