"""Output paths: names that become file names, and folders that must stay where they were given.

Every name a config gives that becomes a file name or a metrics key (a study's, a DLON's, a
problem's) matches :data:`NAME_PATTERN`: a letter or digit, then up to 63 letters, digits,
``_`` or ``-`` (no ``.``, which would split ``<problem>.<model>`` keys; no ``/``). Every output
path built from such a name goes through :func:`safe_child`, which refuses one that would leave
its folder, and every work directory or ``--out`` through :func:`check_output_dir`, which turns
what the file system would refuse later (a folder under a file, an unwritable folder) into an
:class:`~dlonid.errors.InputError` naming the path before anything is written.

The rule of where we write: nothing a user names can make a stage write outside its work
directory (or the report's ``--out`` folder). :func:`check_output_dir` declares such a folder
a *root* (the folder as named: it may itself be a link, e.g. ``data/`` on another disk); every
folder made (:func:`make_dir`, so every atomic write, lock and SQLite file) and every final
artifact path (:func:`check_final_paths`) under a root must resolve, symbolic links followed,
inside the root resolved: a link inside it that leads out (``runs/`` -> ``/elsewhere``) is
refused by :func:`check_inside_root` with an InputError (exit 2) naming the link and its target.
"""

from __future__ import annotations

import os
import re
import sqlite3
from collections.abc import Iterable
from pathlib import Path

from dlonid.errors import DataError, InputError

#: The documented safe pattern of a config ``name`` (README, "Adding a DLON, a problem or a study").
NAME_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9_-]{0,63}$"
NAME_RULE = ("a letter or digit followed by at most 63 letters, digits, '_' or '-' (no '.', "
             "'/' or spaces: it becomes a file name and a metrics key)")
_NAME = re.compile(NAME_PATTERN)


def check_name(name: str) -> str:
    """Return ``name`` if it matches :data:`NAME_PATTERN`; raise ValueError (for pydantic,
    which names the file and field) otherwise."""
    if not isinstance(name, str) or not _NAME.fullmatch(name):
        raise ValueError(f"{name!r} is not a valid name: use {NAME_RULE}")
    return name


def inside(base: Path | str, path: Path | str) -> bool:
    """Whether ``path`` (resolved, symlinks followed) is ``base`` or lies under it."""
    base_r, path_r = Path(base).resolve(), Path(path).resolve()
    return path_r == base_r or base_r in path_r.parents


def safe_child(base: Path | str, name: str) -> Path:
    """``base / name``, refused (InputError) when it would not stay inside ``base``: ``name``
    must be one plain file name, not empty, ``.``, ``..`` or a path."""
    base = Path(base)
    child = base / name
    if (not name or name in {".", ".."} or Path(name).name != name or "/" in name
            or os.sep in name or "\0" in name or not inside(base, child)):
        raise InputError(f"{child}: the output file name {name!r} would not stay inside "
                         f"{base}; rename it ({NAME_RULE})")
    return child


#: The roots declared so far (absolute, as named, links not followed): work directories and
#: ``--out`` folders. A path is checked against the deepest root that holds it by name.
_ROOTS: list[Path] = []


def _lexical(path: Path | str) -> Path:
    """``path`` absolute, ``.``/``..`` folded by name, no link followed."""
    return Path(os.path.abspath(path))


def declare_root(path: Path | str) -> None:
    """Make ``path`` (a work directory or ``--out`` folder, as the user named it) a root of
    :func:`check_inside_root`."""
    p = _lexical(path)
    if p not in _ROOTS:
        _ROOTS.append(p)


def check_inside_root(path: Path | str) -> Path:
    """Refuse (InputError naming the link and its target) a ``path`` to be written (or a
    folder to be made) that lies under a declared root by name but, symbolic links followed,
    outside it: some folder between them is a link that leads out. A path under no root is
    not checked. Returns ``path``."""
    p = _lexical(path)
    roots = [r for r in _ROOTS if p == r or r in p.parents]
    if not roots:
        return Path(path)
    root = max(roots, key=lambda r: len(r.parts))
    if inside(root, p):
        return Path(path)
    link, cur = p, root
    for part in p.relative_to(root).parts:
        cur = cur / part
        if cur.is_symlink() and not inside(root, cur):
            link = cur
            break
    raise InputError(f"{link}: a symbolic link to {os.path.realpath(link)}, outside the work "
                     f"directory {root}; nothing is written outside it: remove the link (or "
                     "give the folder it leads to as the work directory)")


def _first_existing(path: Path) -> Path:
    """``path`` or its nearest ancestor that exists (the folder a mkdir would start in)."""
    p = Path(os.path.abspath(path))
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def check_output_dir(path: Path | str, what: str = "work directory", root: bool = True
                     ) -> Path:
    """Refuse (InputError naming ``path``) a folder that cannot hold outputs: one that is a
    file, lies under a file, or whose nearest existing ancestor is not writable. With
    ``root`` (a work directory or ``--out`` folder), ``path`` becomes a root (module
    docstring), even inside another; without, it must not lead out of its root through a link
    (:func:`check_inside_root`). Creates nothing; returns ``path``."""
    path = Path(path)
    if root:  # as named: a work directory may itself be (or lie under) a link
        declare_root(path)
    else:
        check_inside_root(path)
    if path.exists() and not path.is_dir():
        raise InputError(f"{path}: the {what} is a file, not a folder; give another path")
    top = _first_existing(path)
    if not top.is_dir():
        raise InputError(f"{path}: the {what} lies under {top}, which is a file; give a "
                         "path under a folder")
    if not os.access(top, os.W_OK | os.X_OK):
        raise InputError(f"{path}: the {what} is not writable ({top} does not allow it); "
                         "give a writable folder or change its permissions")
    return path


def make_dir(path: Path | str, what: str = "output folder") -> Path:
    """``mkdir -p path``, with what the file system refuses as an InputError naming it; a
    ``path`` that would lead out of its root through a link is refused before anything is
    made (:func:`check_inside_root`)."""
    path = Path(path)
    check_inside_root(path)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except (FileExistsError, NotADirectoryError) as exc:
        raise InputError(f"{path}: cannot make the {what}: {exc.strerror or exc} (a file is "
                         "in the way); give a path under a folder") from exc
    except PermissionError as exc:
        raise InputError(f"{path}: cannot make the {what}: permission denied; give a "
                         "writable folder") from exc
    except OSError as exc:
        raise InputError(f"{path}: cannot make the {what}: {exc.strerror or exc}; give "
                         "another path") from exc
    return path


def check_final_paths(paths: Iterable[Path | str]) -> None:
    """Refuse (InputError naming it) any of a stage's final artifact paths that could not be
    written: a folder (or a link to one) or another non-regular file at the path, or a folder
    that cannot hold it (:func:`check_output_dir`). Called before a stage writes any of
    them, so that a refusal leaves every artifact as it was. Creates nothing.

    Parameters
    ----------
    paths : every file the stage writes at the end (its metrics, CSVs, networks, ...).
    """
    for path in map(Path, paths):
        if path.is_dir():
            raise InputError(f"{path}: is a folder where a file is to be written; remove it "
                             "or give another path")
        if path.exists() and not path.is_file():
            raise InputError(f"{path}: is not a regular file where a file is to be written; "
                             "remove it or give another path")
        check_output_dir(path.parent, f"folder of {path.name}", root=False)


def sqlite_url(path: Path | str) -> str:
    """The SQLAlchemy URL of the SQLite file ``path`` (absolute), built with the library's URL
    constructor so any legal path works (``?``, ``%``, ``#``, spaces, non-ASCII)."""
    from sqlalchemy.engine import URL

    url = URL.create("sqlite", database=str(Path(path).resolve()))
    return url.render_as_string(hide_password=False)


#: Tables (and some of their columns) every Optuna RDB storage has; a database with tables
#: but not these is another program's.
OPTUNA_TABLES = {"studies": {"study_id", "study_name"}, "trials": {"trial_id", "study_id"},
                 "version_info": {"schema_version"}, "alembic_version": {"version_num"}}


def _sqlite_problem(con: sqlite3.Connection) -> str | None:
    """What makes the open database not an Optuna storage (None: it is one, or is empty)."""
    check = con.execute("PRAGMA quick_check").fetchall()
    if check != [("ok",)]:
        return str(check[0][0])
    tables = {r[0] for r in con.execute("SELECT name FROM sqlite_master WHERE type='table'")}
    if not tables:
        return None  # a new database: Optuna creates its tables
    for table, columns in OPTUNA_TABLES.items():
        have = ({r[1] for r in con.execute(f'PRAGMA table_info("{table}")')}
                if table in tables else set())
        if not columns <= have:
            return (f"another program's SQLite file: it has no Optuna table {table} with "
                    f"columns {', '.join(sorted(columns))}")
    return None


def check_sqlite(path: Path | str, command: str) -> None:
    """Refuse (DataError) an existing ``path`` that is not a readable SQLite database with
    Optuna's tables (an Optuna storage; an empty database is fine); the message says to
    delete or move it. A missing file is fine (it is created). A symbolic link that leads
    out of its folder is refused too (InputError): SQLite would write through it, outside
    the work directory."""
    path = Path(path)
    if path.is_symlink() and not inside(path.parent, path):
        raise InputError(f"{path}: a symbolic link to {os.path.realpath(path)}, outside "
                         f"{path.parent}; the Optuna database is written there, so it must "
                         f"stay inside the work directory: remove the link and run "
                         f"`{command}` again")
    if not path.exists():
        return
    # A hot journal (a writer killed mid-transaction, e.g. kill -9) is rolled back by the next
    # connection that may write; a read-only one fails with "attempt to write a readonly
    # database" on a storage that is fine, so then the check opens it read-write (the stage
    # is about to write it anyway).
    hot = any(path.with_name(path.name + s).exists() for s in ("-journal", "-wal"))
    try:
        con = sqlite3.connect(f"{path.resolve().as_uri()}?mode={'rw' if hot else 'ro'}",
                              uri=True)
        try:
            problem = _sqlite_problem(con)
        finally:
            con.close()
    except (sqlite3.Error, UnicodeDecodeError) as exc:  # the check's text can be garbage too
        problem = str(exc)
    if problem is not None:
        raise DataError(f"{path}: not a readable Optuna database ({problem}); delete it (or "
                        f"move it away) and run `{command}` again (its tuning starts afresh)")
