"""The file names of masctl's run folders, spelled once (docs/sweeps.md, "Layout").

A sweep or search folder ``DIR`` holds `RUN_FILE` (the file as run), `PARTS`/ (the identity
record `record_name` and the part files), `RESULTS` (the merged table) and `MANIFEST`
(provenance and the table's sha256); pareto adds `FRONT_TABLE` and `FRONT_FIGURE`, a search
`SEARCH_SUMMARY` and `SEARCH_FIGURE`. A tune folder holds `TUNED`, `HISTORY` and `CHECKPOINT`.
"""

PARTS = "parts"
RESULTS = "results.csv"
MANIFEST = "manifest.json"
RUN_FILE = "sweep.toml"
FRONT_TABLE = "front.csv"
FRONT_FIGURE = "front.png"
SEARCH_SUMMARY = "search.csv"
SEARCH_FIGURE = "search.png"
TUNED = "tuned.json"
HISTORY = "history.csv"
CHECKPOINT = "checkpoint.npz"


def record_name(kind: str) -> str:
    """The identity record of a run of ``kind`` ("sweep", "search") inside `PARTS`."""
    return f"{kind}.json"
