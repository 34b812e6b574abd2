"""Reading and writing demonstration files: an atomic writer and validating loaders.

``write_demo`` never leaves half a file: it writes a temporary file in the same folder, fsyncs
it and renames it over the target (``os.replace``), so a crash leaves either the old file or the
new one. ``load_demo`` validates every field (see :mod:`expertnav.method.demos.schema`);
``load_demo_dir`` loads a whole folder and reports every bad file at once. Nothing here modifies
or deletes input files.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Iterable

from expertnav.core import fileio
from expertnav.method.demos.schema import Demo, DemoError, validate_demo_dict


def atomic_write(path: str | Path, chunks: Iterable[str]) -> Path:
    """Write the text ``chunks`` to ``path`` atomically (:func:`expertnav.core.fileio.atomic_write`: temp
    file in the same folder + fsync + ``os.replace``). On any error the temp file is removed and an
    existing ``path`` is untouched."""
    return fileio.atomic_write(path, lambda f: f.writelines(chunks))


def atomic_write_text(path: str | Path, text: str) -> Path:
    """:func:`atomic_write` of one string."""
    return atomic_write(path, (text,))


def _json_chunks(d: dict) -> Iterable[str]:
    """The file text, a header key per line and a sample per line (exact float round trip)."""
    yield "{\n"
    for k, v in d.items():
        if k != "samples":
            yield f"  {json.dumps(k)}: {json.dumps(v, allow_nan=False)},\n"
    yield '  "samples": [\n'
    n = len(d["samples"])
    for i, s in enumerate(d["samples"]):
        yield "    " + json.dumps(s, allow_nan=False, separators=(", ", ": ")) + (",\n" if i < n - 1 else "\n")
    yield "  ]\n}\n"


def write_demo(demo: Demo, path: str | Path) -> Path:
    """Validate ``demo`` and write it atomically as JSON to ``path`` (folders are created).

    Raises :class:`DemoError` (nothing written) if the demo would not load back.
    """
    path = Path(path)
    d = demo.to_dict()
    validate_demo_dict(d, where=str(path))
    return atomic_write(path, _json_chunks(d))


def load_demo(path: str | Path) -> Demo:
    """Load and validate one demonstration file; :class:`DemoError` names the file, the sample
    index and the field of the first problem."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise
    except (OSError, UnicodeDecodeError) as e:
        raise DemoError(f"{path}: cannot read: {e}", path=path) from None
    try:
        data = json.loads(text)
    except (ValueError, RecursionError) as e:  # JSONDecodeError; an integer of more digits than int() takes
        # (sys.get_int_max_str_digits); RecursionError: nested too deeply to parse
        raise DemoError(f"{path}: not valid JSON: {e}", path=path) from None
    demo = validate_demo_dict(data, where=str(path))
    demo.path = path
    return demo


def demo_files(folder: str | Path) -> list[Path]:
    """The ``*.json`` files of a folder, sorted by name; clear errors for a missing/empty folder."""
    folder = Path(folder)
    if not folder.exists():
        raise FileNotFoundError(f"demonstration folder {folder} does not exist")
    if not folder.is_dir():
        raise DemoError(f"{folder}: not a folder (expected a folder of *.json demonstration files)", path=folder)
    files = sorted((p for p in folder.glob("*.json") if p.is_file()), key=lambda p: p.name)
    if not files:
        raise DemoError(f"{folder}: no demonstration files (*.json) in this folder", path=folder)
    return files


def load_demo_dir(folder: str | Path) -> list[Demo]:
    """Load every ``*.json`` of ``folder`` sorted by name. If any file is bad, raise one
    :class:`DemoError` listing all bad files (``.errors`` holds each); files are never touched."""
    files = demo_files(folder)
    demos, errors = [], []
    for p in files:
        try:
            demos.append(load_demo(p))
        except DemoError as e:
            errors.append(e)
    if errors:
        lines = "\n".join(f"  {e}" for e in errors)
        raise DemoError(f"{folder}: {len(errors)} of {len(files)} demonstration files are invalid:\n{lines}",
                        path=folder, errors=errors)
    return demos
