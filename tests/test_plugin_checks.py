"""Plug-ins are checked when they load (docs/extending.md): each fault below is refused with one
line (a `ConfigError`) naming the file or object, the value and what is allowed, before any run.
Host-side only: the array checks trace with `jax.eval_shape` and compile nothing."""

from __future__ import annotations

import json

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from masctl import mechanisms, plants, plugins
from masctl.base.config import ConfigError
from masctl.base.registry import Registry
from masctl.lazy import jnp
from masctl.params import ParameterError, ParamSpec

HEAD = (
    "import jax.numpy as jnp\n"
    "from masctl.mechanisms import Mechanism\n"
    "from masctl.params import ParamSpec\n"
    "class T(Mechanism):\n"
    "    name = {name!r}\n"
    "    label = 'probe'\n"
    "    parameters = {parameters}\n"
    "    def fires(self, p, state, step):\n"
    "        {fires}\n"
    "{advance}"
    "MECHANISMS = [T()]\n"
)
GOOD = "return jnp.abs(step.sigma) >= step.level, state"


def plugin(tmp_path, name="probe", parameters="()", fires=GOOD, advance="", file="probe.py"):
    path = tmp_path / file
    path.write_text(HEAD.format(name=name, parameters=parameters, fires=fires, advance=advance))
    return path


@pytest.fixture(autouse=True)
def _unload():
    yield
    plugins.unload_all()


def refused(path, match):
    with pytest.raises(ConfigError, match=match) as info:
        plugins.load_file(path)
    assert "\n" not in str(info.value) and str(path.name) in str(info.value)
    assert plugins.loaded_plugins() == [] and "probe" not in mechanisms.names()


@pytest.mark.parametrize(
    "name, why",
    [
        ("c1", "per-state parameter 'c' of state 1"),
        ("gamma_theta3", "per-state parameter 'gamma_theta'"),
        ("mae_1", "column of the results table"),
        ("triggers_12", "column of the results table"),
        ("seed", "column of the results table"),
        ("diverged", "column of the results table"),
        ("temperature", "column of the results table"),
        ("H", "already registered"),
        ("_hidden", "Python identifier"),
        ("tree_flatten", "reserved"),
        ("x" * 65, "longer than 64"),
    ],
)
def test_a_parameter_name_that_is_or_expands_to_an_existing_name_is_refused(tmp_path, name, why):
    spec = f"(ParamSpec({name!r}, 's', '-', 'x', 3.0),)"
    refused(plugin(tmp_path, parameters=spec), why)


@pytest.mark.parametrize(
    "spec, why",
    [
        ("ParamSpec('trigger_x', 's', '-', 'x', 3.0, domain='postive')", "allowed: positive, "),
        ("ParamSpec('trigger_x', 's', '-', 'x', -1.0)", r"default -1.0 is not a finite number > 0"),
        ("ParamSpec('trigger_x', 's', '-', 'x', 'abc')", "default 'abc' is not a number"),
        ("ParamSpec('trigger_x', 's', '-', 'x', float('nan'), 'real')", "default nan"),
    ],
)
def test_bad_metadata_is_refused_at_load_listing_the_domains(tmp_path, spec, why):
    refused(plugin(tmp_path, parameters=f"({spec},)"), why)


@pytest.mark.parametrize(
    "fires, why",
    [
        ("return (jnp.abs(step.sigma) >= step.level)[:, :1], state", r"shape \(4, 1\)"),
        ("return jnp.abs(step.sigma) * 1.0, state", "a float32 array"),
        ("return jnp.full(step.sigma.shape, jnp.nan), state", "expected a bool array"),
        ("return step.s > 0, state", r"shape \(\)"),
        ("return jnp.abs(step.sigma) >= step.level", "expected a pair"),
        ("raise RuntimeError('boom')", "raised RuntimeError: boom"),
        ("raise SystemExit(1)", "raised SystemExit"),
    ],
)
def test_a_mask_that_is_not_bool_m_by_b_is_refused(tmp_path, fires, why):
    refused(plugin(tmp_path, fires=fires), why)


@pytest.mark.parametrize(
    "body, why",
    [
        ("return jnp.zeros(3)", "advance returned a float32 array of shape"),
        ("return (state, state)", "expected the structure"),
    ],
)
def test_an_advance_that_changes_the_state_is_refused(tmp_path, body, why):
    advance = f"    def advance(self, p, state, mask, step, v, after, active):\n        {body}\n"
    refused(plugin(tmp_path, advance=advance), why)


@pytest.mark.parametrize(
    "body, why",
    [
        ("return [iota[0]]", "list of n = 2 terms"),
        ("return [iota[0], iota[1][:, :1]]", r"f_2 is a float32 array of shape \(4, 1\)"),
        ("return [iota[0], iota[1] > 0]", "f_2 has dtype bool"),
        ("return None", "list of n = 2 terms"),
    ],
)
def test_a_plant_nonlinearity_of_the_wrong_shape_is_refused(tmp_path, body, why):
    path = tmp_path / "plantx.py"
    path.write_text(
        "from masctl.plants import Plant\n"
        "class P(Plant):\n    name = 'plantx'\n    label = 'x'\n"
        f"    def nonlinearity(self, iota):\n        {body}\n"
        "PLANTS = [P()]\n"
    )
    with pytest.raises(ConfigError, match=why):
        plugins.load_file(path)
    assert "plantx" not in plants.names()


@pytest.mark.parametrize(
    "text, why",
    [
        ("raise RuntimeError('at import')", "importing it failed: RuntimeError: at import"),
        ("raise SystemExit(3)", "importing it failed: SystemExit: 3"),
        ("raise KeyboardInterrupt", "importing it failed: KeyboardInterrupt"),
        ("MECHANISMS = 5", r"MECHANISMS = 5 \(int\); expected a list"),
        ("MECHANISMS = 'abc'", "expected a list"),
        ("class E(BaseException): pass\nraise E('own')", "importing it failed: E: own"),
        ("raise GeneratorExit", "importing it failed: GeneratorExit"),
        (
            "from masctl.mechanisms import Mechanism\nclass X(Mechanism):\n    label = 'x'\n"
            "    @property\n    def name(self):\n        raise RuntimeError('no')\n"
            "MECHANISMS = [X()]",
            "mechanism 'X': checking it raised RuntimeError: no",
        ),
    ],
)
def test_a_crashing_plugin_gives_one_line_naming_its_file(tmp_path, text, why):
    path = tmp_path / "crash.py"
    path.write_text(text + "\n")
    with pytest.raises(ConfigError, match=why) as info:
        plugins.load_file(path)
    assert "crash.py" in str(info.value) and "\n" not in str(info.value)


def test_cli_exits_2_for_a_plugin_that_raises_systemexit(tmp_path, capsys):
    from masctl.cli import main

    path = tmp_path / "crash.py"
    path.write_text("raise SystemExit(0)\n")
    assert main(["--plugin", str(path), "scenario", "x.toml"]) == 2
    err = capsys.readouterr().err
    assert "crash.py" in err and "Traceback" not in err and err.count("\n") == 1


def test_missing_file_and_invalid_name_are_reported_as_what_they_are(tmp_path):
    with pytest.raises(plugins.PluginError, match="no such file"):
        plugins.load_file(tmp_path / "absent.py")
    with pytest.raises(plugins.PluginError, match="a folder, not a Python file"):
        plugins.load_file(tmp_path)
    refused(plugin(tmp_path, name="my-trig"), "not a valid Python identifier")
    refused(plugin(tmp_path, name="EVENT"), "already registered \\(names are case-insensitive")
    for obj in (5, None, object()):  # the Python API: masctl's own error, never AttributeError
        with pytest.raises(ConfigError, match="not a masctl.mechanisms.Mechanism"):
            mechanisms.register(obj)
        with pytest.raises(ConfigError, match="not a masctl.plants.Plant"):
            plants.register(obj)
    with pytest.raises(plugins.PluginError, match="not a path"):
        plugins.load_file(5)


def test_a_plugin_is_registered_whole_or_not_at_all(tmp_path):
    path = tmp_path / "two.py"
    path.write_text(
        plugin(tmp_path).read_text().replace("MECHANISMS = [T()]", "")
        + "from masctl.mechanisms import Alias\n"
        "class U(T):\n    name = 'probe2'\n    aliases = (Alias('PROBE'),)\n"
        "MECHANISMS = [T(), U()]\n"
    )  # each passes alone; U's trigger name clashes with T's only once T is registered
    with pytest.raises(ConfigError, match="trigger name 'PROBE' is already registered"):
        plugins.load_file(path)
    assert "probe" not in mechanisms.names() and plugins.loaded_plugins() == []


def test_the_identity_covers_the_plugins_own_helper_modules(tmp_path):
    import sys

    from masctl.files.store import identity

    (tmp_path / "probe_helper_mod.py").write_text("LEVEL = 1\n")
    path = plugin(tmp_path, fires="return jnp.abs(step.sigma) >= step.level * LEVEL, state")
    text = path.read_text()
    path.write_text(
        "import sys, pathlib\nsys.path.insert(0, str(pathlib.Path(__file__).parent))\n"
        "from probe_helper_mod import LEVEL\n" + text
    )
    try:
        first = plugins.load_file(path)["helpers"]
        assert first.startswith("probe_helper_mod=")
        assert identity.plugins()[0]["helpers"] == first
        plugins.unload_all()
        del sys.modules["probe_helper_mod"]
        (tmp_path / "probe_helper_mod.py").write_text("LEVEL = 2\n")
        assert plugins.load_file(path)["helpers"] != first  # so a resume refuses it
    finally:
        sys.modules.pop("probe_helper_mod", None)
        sys.path.remove(str(tmp_path))


def test_files_name_mechanisms_and_never_a_plugins_load_order_code(tmp_path):
    from masctl.experiments.sweep import SweepError, parse_sweep

    spec = parse_sweep('[parameters]\nmechanism = "Continuous"\n')
    assert float(spec.base_params["mechanism"]) == mechanisms.code_of("continuous")
    plugins.load_file(plugin(tmp_path))
    code = mechanisms.code_of("probe")
    spec = parse_sweep('[parameters]\nmechanism = "probe"\n')
    assert float(spec.base_params["mechanism"]) == code
    with pytest.raises(SweepError, match="give its name \\('probe'\\)"):
        parse_sweep(f"[parameters]\nmechanism = {code}\n")
    with pytest.raises(SweepError, match="'mixd': unknown"):
        parse_sweep('[parameters]\nmechanism = "mixd"\n')
    from masctl.params import parse_value

    assert float(parse_value("mechanism", "PROBE")) == code  # --set mechanism=NAME, any case
    with pytest.raises(ParameterError, match="depends on the load order"):
        parse_value("mechanism", str(code))


def test_a_folder_made_with_a_plugin_names_the_file_it_needs(tmp_path):
    from masctl.files.store.folder import RunFolder

    class Folder(RunFolder):
        kind = "sweep"

    record = plugins.load_file(plugin(tmp_path))
    folder = Folder(tmp_path / "run")
    folder.parts.mkdir(parents=True)
    assert folder.record({"x": 1}, {}, {})["plugins"] == plugins.loaded_plugins()
    assert plugins.folder_hint(folder.root) == ""  # loaded now
    plugins.unload_all()
    hint = plugins.folder_hint(folder.root)
    assert f"give --plugin {record['source']}" in hint
    meta = tmp_path / "old.json"  # an older record: the identity's names only
    meta.write_text(json.dumps({"identity": {"environment": {"plugins": [record]}}}))
    assert "probe" in plugins.folder_hint(meta)
    assert plugins.folder_hint(tmp_path / "absent") == ""


def test_run_start_check_uses_the_runs_own_shapes(tmp_path):
    """A mask built for the paper's 4 agents passes the load check and is refused for a run of
    another size, before anything compiles."""
    import masctl
    from masctl.mechanisms.shapes import check_shapes

    plugins.load_file(plugin(tmp_path, fires="return jnp.zeros((4, step.v.shape[1]), bool), state"))
    check_shapes(masctl.paper_scenario(), 3)
    with pytest.raises(ConfigError, match="M = 5"):
        check_shapes(_Sized(5, 2, "paper"), 3)


class _Sized:
    def __init__(self, n_agents, n_states, plant):
        self.n_agents, self.n_states, self.plant = n_agents, n_states, plant


def test_one_registry_idiom():
    reg: Registry[int] = Registry("thing", [("a", 1), ("b", 2)], error=ParameterError, ordered=True)
    reg.register(3, name="c")
    reg.register(4, name="d")
    assert reg.names() == ("a", "b", "c", "d") and reg.code_of("c") == 2
    with pytest.raises(ParameterError, match="thing 'cc': unknown. Did you mean 'c'"):
        reg.get("cc")
    with pytest.raises(ValueError, match="only the last"):
        reg.unregister("c")
    with pytest.raises(ValueError, match="not a plug-in's"):
        reg.unregister("a")
    view = reg.live(reg.names)
    reg.unregister("d")
    assert list(view) == ["a", "b", "c"] and "c" in view and reg.builtins() == ("a", "b")


# --- property: any plug-in object is loaded and sound, or refused with one line ----------------

MASKS = {
    "good": lambda step: jnp.abs(step.sigma) >= step.level,
    "m1": lambda step: (jnp.abs(step.sigma) >= step.level)[:, :1],
    "float": lambda step: jnp.abs(step.sigma),
    "int": lambda step: (jnp.abs(step.sigma) >= step.level).astype(int),
    "scalar": lambda step: step.s > 0,
    "transposed": lambda step: (jnp.abs(step.sigma) >= step.level).T,
}
STATES = {
    "none": (lambda shape: (), lambda s: s),
    "counter": (lambda shape: jnp.zeros(shape, jnp.int32), lambda s: s + 1),
    "grows": (lambda shape: jnp.zeros(shape), lambda s: jnp.stack([s, s])),
    "retyped": (lambda shape: jnp.zeros(shape, jnp.int32), lambda s: s * 0.5),
}
NAMES = st.sampled_from(["trigger_q", "c1", "mae_2", "seed", "H", "run", "trigger_r", "x-y", ""])
DOMAINS = st.sampled_from(["positive", "real", "flag", "nonnegative", "postive", "mechanism"])
DEFAULTS = st.sampled_from([1.0, 0.0, -2.0, float("nan"), float("inf"), "1", True])


def _make(name, mask, state, param, domain, default):
    init, step_state = STATES[state]

    class Gen(mechanisms.Mechanism):
        label = "generated"
        parameters = (ParamSpec(param, "q", "-", "gen", default, domain=domain),)

        def initial(self, p, shape, dtype):
            return init(shape)

        def fires(self, p, s, step):
            return MASKS[mask](step), s

        def advance(self, p, s, m, step, v, after, active):
            return step_state(s)

    Gen.name = name
    return Gen()


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    name=st.sampled_from(["gen_ok", "my-trig", "", "event", "gen2"]),
    mask=st.sampled_from(sorted(MASKS)),
    state=st.sampled_from(sorted(STATES)),
    param=NAMES,
    domain=DOMAINS,
    default=DEFAULTS,
)
def test_any_generated_mechanism_is_sound_or_refused_in_one_line(
    name, mask, state, param, domain, default
):
    import jax
    import numpy as np

    m = _make(name, mask, state, param, domain, default)
    try:
        mechanisms.register(m, "plug-in gen.py")
    except ConfigError as err:
        assert "\n" not in str(err) and str(err).startswith("plug-in gen.py: ")
        assert m not in mechanisms.registered()
        return
    try:
        assert mask == "good" and state in ("none", "counter")
        p = {s.name: jnp.full((4, 2), 0.5) for s in (*mechanisms.parameters(),)}
        from masctl.model.loop_params import LoopParams

        lp = LoopParams({**p, "mechanism": jnp.zeros((4, 2))})
        sigma = jnp.asarray(np.linspace(-1, 1, 8).reshape(4, 2), jnp.float32)
        step = mechanisms.Step(sigma * 0, sigma, sigma, sigma * 0 + 0.1, sigma * 0 + 0.5, 0, 1e-3)
        fired, _ = m.fires(lp, m.initial(lp, (4, 2), jnp.float32), step)
        assert fired.dtype == jnp.bool_ and fired.shape == (4, 2)
        assert bool(jax.numpy.isfinite(sigma).all())
    finally:
        mechanisms.unregister(m.name)


def test_trigger_labels_read_every_parameter_an_alias_pins(tmp_path):
    """A plug-in alias that pins its own parameter (not H) labels runs by it; the label used
    to be computed from H alone (a KeyError for such an alias)."""
    from masctl.cli.simulate import _trigger_name

    text = plugin(tmp_path, parameters="(ParamSpec('trigger_x', 's', '-', 'x', 1.0),)")
    text.write_text(
        text.read_text().replace(
            "    label = 'probe'\n",
            "    label = 'probe'\n    from masctl.mechanisms import Alias\n"
            "    aliases = (Alias('px0', fixed={'trigger_x': 0.0}), Alias('px'))\n",
        )
    )
    plugins.load_file(text)
    code = float(mechanisms.code_of("probe"))
    assert "trigger_x" in mechanisms.fixed_parameters()
    params = {"mechanism": code, "H": 0.6, "trigger_x": 0.0}
    assert mechanisms.trigger_label(code, params) == "px0" == _trigger_name(params)
    assert _trigger_name({**params, "trigger_x": 2.0}) == "px"
