"""`masctl.base.cpu`: XLA flags only where the installed jaxlib knows them (host side, no JAX)."""

import pytest

from masctl.base import cpu


def test_the_installed_jaxlib_knows_every_setting():
    """The scan of jaxlib's libraries finds every setting (else the CLI would run slower, with
    other rounding, and the same-bits baseline would not hold)."""
    assert cpu.known_flags() == {name for name, _ in cpu.applicable()}


def test_an_unknown_flag_is_left_out_with_a_warning(monkeypatch):
    monkeypatch.setattr(cpu, "backend_started", lambda: False)
    monkeypatch.delenv(cpu.OPT_OUT, raising=False)
    monkeypatch.setenv("XLA_FLAGS", "")
    known = cpu.known_flags() - {"xla_cpu_use_fusion_emitters"}
    monkeypatch.setattr(cpu, "known_flags", lambda: known)
    with pytest.warns(RuntimeWarning, match="does not know --xla_cpu_use_fusion_emitters"):
        assert cpu.configure_cpu(devices=2)
    flags = cpu.os.environ["XLA_FLAGS"]
    assert "fusion_emitters" not in flags and "--xla_cpu_prefer_vector_width=512" in flags
    assert "--xla_force_host_platform_device_count=2" in flags
    assert cpu.configured()  # every setting this jaxlib knows is in place


def test_names_are_found_in_a_library_file(tmp_path):
    lib = tmp_path / "libfake.so"
    lib.write_bytes(b"\0junk xla_cpu_prefer_vector_width more\0")
    (tmp_path / "empty.so").write_bytes(b"")
    names = ["xla_cpu_prefer_vector_width", "xla_cpu_use_fusion_emitters"]
    assert cpu._names_in(lib, names) == {"xla_cpu_prefer_vector_width"}
    assert cpu._names_in(tmp_path / "empty.so", names) == set()
