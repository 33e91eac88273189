"""The mutant list (tests/mutants.toml) stays in step with the code: every mutant applies to this
tree, so a refactor that moves or rewrites a mutated snippet fails here, naming the mutant to
re-target, instead of leaving a mutant that silently tests nothing (docs/mutation.md). Host-side
only: tests/mutants.py's own loader and snippet rule, no JAX, no mutant run."""

import mutants


def test_every_mutant_applies():
    _, listed = mutants.load()
    stale = [f"{m.id}: {why}" for m in listed if (why := mutants.applies(m, mutants.ROOT))]
    assert not stale, (
        f"{len(stale)} stale mutant(s) in tests/mutants.toml (no snippet occurs exactly once in "
        "its file): point each at the code's new home, or delete it if the logic is gone:\n"
        + "\n".join(stale)
    )


def test_every_mutant_changes_its_file_and_has_tests():
    modules, listed = mutants.load()
    for m in listed:
        found = mutants.snippet(m, mutants.ROOT)
        if isinstance(found, tuple):  # a stale one fails test_every_mutant_applies
            assert found[0] != found[1], f"{m.id}: the replacement is the original"
        assert mutants.test_files(m, modules, mutants.ROOT), f"{m.id}: none of its tests exist"
