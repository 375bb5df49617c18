"""``meii-model meshes``: the generated meshes of both arms written into ``DIR/right`` and
``DIR/left``.

Each arm folder is opened from the descriptor of ``DIR`` without following links
(:class:`ArmFolders`): a symbolic link at ``DIR/right`` is refused, never written through;
each file is written atomically inside that descriptor
(:func:`meii_model.files.output.write_in_folder`). A file of a mesh's name that holds other
bytes is kept, and the command refused, unless the caller allows replacing it.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

from meii_model.errors import InputError
from meii_model.files.output import check_in_folder, write_in_folder
from meii_model.files.reading import open_folder
from meii_model.robot.meshes import generate_meshes, stl_bytes
from meii_model.robot.model import ARMS, build_model

#: The most conflicting file names a refusal lists.
SHOWN = 5


def write_arm_meshes(root: Path, keep: bool) -> Iterator[tuple[str, Path, int]]:
    """Write both arms' meshes under ``root``; yield (arm, its folder, files written) as each
    arm is done. ``keep``: a file of a mesh's name holding other bytes is not replaced (the
    whole command is refused, before anything is written)."""
    root = Path(root)
    with ArmFolders(root, create=False) as folders:  # a link at an arm folder: refused first
        for arm in ARMS:
            folders.opened(arm)
    plans = {arm: {name: stl_bytes(mesh)
                   for name, mesh in generate_meshes(build_model(arm)).items()}
             for arm in ARMS}  # fmt: skip
    if keep:
        with ArmFolders(root, create=False) as folders:  # a look first: refuse before writing
            conflicts = [str(root / arm / name) for arm, files in plans.items()
                         for name, data in files.items()
                         if folders.existing(arm, name) not in (None, data)]  # fmt: skip
        if conflicts:
            more = f" and {len(conflicts) - SHOWN} more" if len(conflicts) > SHOWN else ""
            raise InputError(f"--out {root}: {', '.join(conflicts[:SHOWN])}{more} already exist "
                             "with other content; not replacing them (pass --force)")  # fmt: skip
    with ArmFolders(root, create=True) as folders:
        for arm, files in plans.items():
            for name, data in files.items():
                folders.write(arm, name, data)
            yield arm, root / arm, len(files)


class ArmFolders:
    """The arm folders ``root/right``, ``root/left``, each opened from ``root``'s descriptor
    without following links (a symbolic link there is refused, never written through), and
    created there when missing (``create``)."""

    def __init__(self, root: Path, create: bool) -> None:
        self.root, self.create = Path(root), create
        self.fds: dict[str, int | None] = {}
        self.root_fd: int | None = None

    def __enter__(self) -> ArmFolders:
        if self.root.exists():
            self.root_fd = open_folder(self.root, f"--out {self.root}")
        return self

    def _fd(self, arm: str) -> int | None:
        """The arm folder's descriptor, opened (and, with ``create``, made) on first use."""
        if arm not in self.fds:
            if self.root_fd is None and self.create:
                try:
                    self.root.mkdir(parents=True, exist_ok=True)
                except OSError as exc:
                    raise InputError(f"--out {self.root}: cannot create it "
                                     f"({exc.strerror})") from None  # fmt: skip
                self.root_fd = open_folder(self.root, f"--out {self.root}")
            self.fds[arm] = self._open(arm)
        return self.fds[arm]

    def _open(self, arm: str) -> int | None:
        where = f"--out {self.root / arm}"
        if self.root_fd is None:
            return None
        flags = os.O_RDONLY | getattr(os, "O_DIRECTORY", 0) | getattr(os, "O_NOFOLLOW", 0)
        for _ in range(2):
            try:
                return os.open(arm, flags, dir_fd=self.root_fd)
            except FileNotFoundError:
                if not self.create:
                    return None
                try:
                    os.mkdir(arm, 0o777, dir_fd=self.root_fd)
                except FileExistsError:
                    continue
                except OSError as exc:
                    raise InputError(f"{where}: cannot create it ({exc.strerror})") from None
            except OSError as exc:
                if os.path.islink(self.root / arm):
                    raise InputError(f"{where}: is a symbolic link; meshes are never written "
                                     "through a link") from None  # fmt: skip
                raise InputError(f"{where}: not a folder ({exc.strerror})") from None
        raise InputError(f"{where}: cannot create it")  # pragma: no cover

    def opened(self, arm: str) -> bool:
        """Whether the arm folder is there (refused when it is a link or not a folder)."""
        return self._fd(arm) is not None

    def existing(self, arm: str, name: str) -> bytes | None:
        """The bytes of ``arm/name`` if it is there (refused if it is not a regular file)."""
        fd = self._fd(arm)
        if fd is None or not check_in_folder(fd, name, f"--out {self.root / arm / name}"):
            return None
        handle = os.open(name, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0), dir_fd=fd)
        with os.fdopen(handle, "rb") as fh:
            return fh.read()

    def write(self, arm: str, name: str, data: bytes) -> None:
        write_in_folder(self._fd(arm), self.root / arm, name, data, "--out")

    def __exit__(self, *exc) -> None:
        for fd in self.fds.values():
            if fd is not None:
                os.close(fd)
        self.fds = {}
        if getattr(self, "root_fd", None) is not None:
            os.close(self.root_fd)
            self.root_fd = None


__all__ = ["ArmFolders", "write_arm_meshes"]
