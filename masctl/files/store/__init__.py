"""The one run-folder store under sweep, search and tune: the identity of a run
(`identity`), self-checking part files (`parts`), the lock (`lock`) and the folder itself
(`folder`: claim, record, parts, sessions, merge, manifest). docs/guarantees.md lists what it
promises."""

from masctl.files.store.folder import PartDamaged, RunFolder, StoreError, WorkError
from masctl.files.store.identity import canonical, differences, digest, environment

__all__ = [
    "PartDamaged",
    "RunFolder",
    "StoreError",
    "WorkError",
    "canonical",
    "differences",
    "digest",
    "environment",
]
