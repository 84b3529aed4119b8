"""Safe extraction of an uploaded model archive (``.zip`` or ``.tar.gz``) into a new folder.

Only regular files and folders are written, each at its member path below the folder: an
absolute path, a ``..`` component, a backslash or NUL in a name, a duplicate member, a symbolic
or hard link, a device file, a FIFO or an encrypted member refuses the whole archive
(:class:`~api.errors.InvalidArchive`, 422). More members than ``max_members`` or more than
``max_bytes`` uncompressed (as the headers declare, and as actually written) is
:class:`~api.errors.PayloadTooLarge` (413); anything but a zip or gzip stream is
:class:`~api.errors.UnsupportedMediaType` (415). Nothing in an archive is executed, and file
modes are not carried over (files 0o644, folders 0o755).
"""

from __future__ import annotations

import gzip
import io
import re
import shutil
import stat
import tarfile
import tempfile
import zipfile
import zlib
from pathlib import Path, PurePosixPath
from typing import IO, BinaryIO, Generic, TypeVar

from api.errors import InvalidArchive, PayloadTooLarge, UnsupportedMediaType

__all__ = ["ALLOWED_ARCHIVES", "archive_kind", "extract_archive", "member_path", "remove_tree"]

ALLOWED_ARCHIVES = ".zip or .tar.gz (.tgz, a gzip-compressed tar)"
_ZIP_MAGIC = (b"PK\x03\x04", b"PK\x05\x06")
_GZIP_MAGIC = b"\x1f\x8b"
_CHUNK = 1 << 20
_TAR_BLOCKS_PER_MEMBER = 4
"""512-byte blocks a tar may spend per member beyond its data: header, PAX header, padding."""
_READ_ERRORS = (
    gzip.BadGzipFile,
    zipfile.BadZipFile,
    zipfile.LargeZipFile,
    tarfile.TarError,
    NotImplementedError,
    RuntimeError,
    EOFError,
    zlib.error,
    ValueError,
)


def archive_kind(content: bytes, filename: str | None) -> str:
    """``zip`` or ``tar.gz`` by the first bytes (not the name), else 415."""
    if content.startswith(_ZIP_MAGIC):
        return "zip"
    if content.startswith(_GZIP_MAGIC):
        return "tar.gz"
    raise UnsupportedMediaType(
        f"archive {filename!r} is neither a zip nor a gzip-compressed tar (by its first bytes); "
        f"upload the model files as a {ALLOWED_ARCHIVES}"
    )


def member_path(name: str, what: str = "archive member") -> PurePosixPath:
    """The relative path a member name stands for, or :class:`InvalidArchive` saying why."""
    if not name or "\x00" in name or "\\" in name:
        raise InvalidArchive(
            f"{what} {name!r}: an empty name, a NUL or a backslash is not allowed; "
            "paths are relative, separated by /"
        )
    if name.startswith("/") or re.match(r"^[A-Za-z]:", name):
        raise InvalidArchive(
            f"{what} {name!r}: absolute paths are not allowed; paths must be relative to the "
            "archive's top"
        )
    parts = [p for p in name.split("/") if p not in ("", ".")]
    if ".." in parts:
        raise InvalidArchive(
            f"{what} {name!r}: '..' (path traversal) is not allowed; paths must stay inside "
            "the archive"
        )
    if not parts:
        raise InvalidArchive(f"{what} {name!r}: names no file")
    return PurePosixPath(*parts)


def _check_count(count: int, max_members: int) -> None:
    if count > max_members:
        raise PayloadTooLarge(
            f"the archive has more than {max_members} members (files and folders); "
            f"at most {max_members} are allowed"
        )


def _check_total(total: int, max_bytes: int) -> None:
    if total > max_bytes:
        raise PayloadTooLarge(
            f"the archive's files add up to more than {max_bytes} bytes uncompressed; "
            f"at most {max_bytes} bytes are allowed"
        )


def _special(kind: str, name: str) -> InvalidArchive:
    return InvalidArchive(
        f"archive member {name!r} is a {kind}; only regular files and folders are allowed "
        "(no symbolic or hard links, devices or FIFOs)"
    )


Member = TypeVar("Member", zipfile.ZipInfo, tarfile.TarInfo)


class _Plan(Generic[Member]):
    """Members checked before anything is written: folders, and files with their sizes."""

    def __init__(self) -> None:
        self.folders: set[PurePosixPath] = set()
        self.files: dict[PurePosixPath, Member] = {}

    def add(self, path: PurePosixPath, name: str, *, folder: bool, handle: Member) -> None:
        if path in self.files or (not folder and path in self.folders):
            raise InvalidArchive(f"archive member {name!r} appears twice; names must be unique")
        if folder:
            self.folders.add(path)
        else:
            self.files[path] = handle

    def check_tree(self) -> None:
        for path in self.files:
            for parent in path.parents:
                if parent in self.files:
                    raise InvalidArchive(
                        f"archive member {str(parent)!r} is a file and also a folder of "
                        f"{str(path)!r}"
                    )


def _write(dest: Path, path: PurePosixPath, source: IO[bytes], budget: list[int]) -> None:
    target = dest.joinpath(*path.parts)
    if dest not in target.parents:  # cannot happen after member_path; kept as a guard
        raise InvalidArchive(f"archive member {str(path)!r} would leave the upload folder")
    target.parent.mkdir(parents=True, exist_ok=True)
    with open(target, "xb") as out:
        while chunk := source.read(_CHUNK):
            budget[0] -= len(chunk)
            if budget[0] < 0:
                raise PayloadTooLarge(
                    "the archive's files uncompress to more than their headers declare and "
                    "than the limit allows"
                )
            out.write(chunk)
    target.chmod(0o644)


def _zip_plan(archive: zipfile.ZipFile, max_members: int, max_bytes: int) -> _Plan[zipfile.ZipInfo]:
    infos = archive.infolist()
    _check_count(len(infos), max_members)
    _check_total(sum(info.file_size for info in infos), max_bytes)
    plan: _Plan[zipfile.ZipInfo] = _Plan()
    for info in infos:
        path = member_path(info.filename)
        mode = info.external_attr >> 16
        kind = stat.S_IFMT(mode)
        if kind == stat.S_IFLNK:
            raise _special("symbolic link", info.filename)
        if kind not in (0, stat.S_IFREG, stat.S_IFDIR):
            raise _special("device file, FIFO or socket", info.filename)
        if info.flag_bits & 0x1:
            raise InvalidArchive(
                f"archive member {info.filename!r} is encrypted; upload an unencrypted archive"
            )
        folder = info.is_dir() or kind == stat.S_IFDIR
        plan.add(path, info.filename, folder=folder, handle=info)
    return plan


def _tar_plan(archive: tarfile.TarFile, max_members: int, max_bytes: int) -> _Plan[tarfile.TarInfo]:
    plan: _Plan[tarfile.TarInfo] = _Plan()
    count, total = 0, 0
    for member in archive:
        count += 1
        _check_count(count, max_members)
        path = member_path(member.name)
        if member.issym():
            raise _special("symbolic link", member.name)
        if member.islnk():
            raise _special("hard link", member.name)
        if member.ischr() or member.isblk():
            raise _special("device file", member.name)
        if member.isfifo():
            raise _special("FIFO", member.name)
        if not (member.isfile() or member.isdir()):
            raise _special("special member", member.name)
        total += member.size
        _check_total(total, max_bytes)
        plan.add(path, member.name, folder=member.isdir(), handle=member)
    return plan


def _gunzip(content: bytes, out: BinaryIO, bound: int) -> None:
    """Decompress into ``out``, refusing more than ``bound`` bytes (before tarfile reads any
    header: a PAX header of any declared size would be read into memory)."""
    written = 0
    with gzip.GzipFile(fileobj=io.BytesIO(content)) as stream:
        while chunk := stream.read(_CHUNK):
            written += len(chunk)
            if written > bound:
                raise PayloadTooLarge(
                    f"the archive uncompresses to more than {bound} bytes (the limit of "
                    "the files' total size plus tar headers)"
                )
            out.write(chunk)
    out.seek(0)


def extract_archive(
    content: bytes,
    filename: str | None,
    dest: Path,
    *,
    max_members: int,
    max_bytes: int,
) -> list[str]:
    """Extract ``content`` into the existing empty folder ``dest``; the files written, as
    relative POSIX paths in archive order. On an error ``dest`` may hold some files: the caller
    removes it."""
    kind = archive_kind(content, filename)
    dest = Path(dest).resolve()
    folders: set[PurePosixPath] = set()
    files: list[PurePosixPath] = []
    budget = [max_bytes]
    try:
        if kind == "zip":
            with zipfile.ZipFile(io.BytesIO(content)) as archive:
                plan = _zip_plan(archive, max_members, max_bytes)
                plan.check_tree()
                folders, files = plan.folders, list(plan.files)
                for path, info in plan.files.items():
                    with archive.open(info) as source:
                        _write(dest, path, source, budget)
        else:
            bound = max_bytes + 512 * _TAR_BLOCKS_PER_MEMBER * (max_members + 2)
            with tempfile.TemporaryFile(dir=dest) as raw:
                _gunzip(content, raw, bound)
                with tarfile.open(fileobj=raw, mode="r:") as tar:
                    members = _tar_plan(tar, max_members, max_bytes)
                    members.check_tree()
                    folders, files = members.folders, list(members.files)
                    for path, member in members.files.items():
                        extracted = tar.extractfile(member)
                        if extracted is None:
                            raise _special("special member", str(path))
                        with extracted:
                            _write(dest, path, extracted, budget)
    except _READ_ERRORS as exc:
        raise InvalidArchive(
            f"the {kind} archive cannot be read: {exc}; upload a complete, unencrypted "
            f"{ALLOWED_ARCHIVES}"
        ) from None
    except OSError as exc:
        name = str(exc.filename or "?").removeprefix(str(dest) + "/")
        raise InvalidArchive(
            f"the {kind} archive cannot be extracted: {name}: {exc.strerror or exc}"
        ) from None
    for folder in folders:
        target = dest.joinpath(*folder.parts)
        target.mkdir(parents=True, exist_ok=True)
    for target in (dest, *[p for p in dest.rglob("*") if p.is_dir()]):
        target.chmod(0o755)
    return [str(path) for path in files]


def remove_tree(folder: Path) -> None:
    """Remove an upload folder and everything in it (no error when it is gone)."""
    shutil.rmtree(folder, ignore_errors=True)
