"""The files are the ones the build wrote: SHA-256 of each equals the manifest's.

The manifest is written last by the build and lists every other file with its hash; a file
edited afterwards (by hand or by a tool) fails here. The content checks do not rely on this:
they catch a changed file even when the manifest's hashes are updated to match.
"""

from __future__ import annotations

from meii_model.validate.context import Context
from meii_model.validate.report import CheckResult, Failure, count_check
from meii_model.writers.manifest import file_sha256

GROUP = "hashes"


def run(ctx: Context) -> list[CheckResult]:
    failures, checked = [], 0
    root = ctx.build_dir.resolve()
    for role, entry in sorted(ctx.manifest["files"].items()):
        relative = str(entry.get("path", ""))
        path = ctx.build_dir / relative
        checked += 1
        if not path.resolve().is_relative_to(root):
            failures.append(Failure(relative, role, f"manifest.json: file {relative!r} ({role}) "
                                    "is outside the build folder"))  # fmt: skip
        elif not path.is_file():
            failures.append(Failure(relative, role, f"{relative}: listed in manifest.json "
                                    f"({role}) but missing from the build"))  # fmt: skip
        else:
            actual = file_sha256(path)
            if actual != entry.get("sha256"):
                failures.append(Failure(
                    relative, role,
                    f"{relative}: SHA-256 {actual[:16]}... differs from manifest.json's "
                    f"{str(entry.get('sha256'))[:16]}... (changed after the build)",
                ))  # fmt: skip
    return [count_check("file hashes (SHA-256) vs manifest.json", GROUP, "files differ",
                        failures, {"files_checked": checked})]  # fmt: skip


__all__ = ["run"]
