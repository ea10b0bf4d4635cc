"""Registries over real entry points of fake distributions written to a temporary folder."""

from __future__ import annotations

import subprocess
import sys
import textwrap
import warnings
from importlib import metadata

import numpy as np
import pytest

from specframe.plugin import registry
from specframe.errors import (
    BlockedPluginError,
    ParameterError,
    PluginClashError,
    PluginLoadError,
    UnknownPluginError,
)
from specframe.plugin.interfaces import Signal
from specframe.plugin.registry import Registry

PLUGIN_MODULE = '''
import numpy as np
from specframe.plugin.interfaces import Signal

class Ones(Signal):
    name = "ones"
    summary = "a constant signal of ones"
    def __init__(self, value: float = 1.0):
        self.value = value
    def compute(self, shape):
        return np.full(shape.n_vertices, self.value)

class OtherOnes(Ones):
    summary = "another constant"

class Misnamed(Ones):
    name = "not_the_entry_point_name"

class NotASignal:
    name = "plain"
'''


def make_distribution(root, dist, entries, group="specframe.signals", version="1.0"):
    """Write ``<dist>-<version>.dist-info`` with the given ``{name: value}`` entry points."""
    info = root / f"{dist.replace('-', '_')}-{version}.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {dist}\nVersion: {version}\n")
    lines = "\n".join(f"{k} = {v}" for k, v in entries.items())
    (info / "entry_points.txt").write_text(f"[{group}]\n{lines}\n")


@pytest.fixture
def site(tmp_path, monkeypatch):
    """A folder on sys.path holding the module ``fakeplugins`` and fake distributions."""
    (tmp_path / "fakeplugins.py").write_text(PLUGIN_MODULE)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delenv("SPECFRAME_BLOCK_PLUGINS", raising=False)
    sys.modules.pop("fakeplugins", None)
    return tmp_path


def registry_over(root, kind="signal"):
    eps = [ep for dist in metadata.distributions(path=[str(root)]) for ep in dist.entry_points]
    return Registry(kind, entry_points=[ep for ep in eps if ep.group == registry.KINDS[kind]])


def test_discovery_get_and_create(site):
    make_distribution(site, "acme-signals", {"ones": "fakeplugins:Ones"})
    reg = registry_over(site)
    assert reg.names() == ["ones"]
    cls = reg.get("ones")
    assert cls.__name__ == "Ones" and issubclass(cls, Signal)
    obj = reg.create("ones", value=2.0)
    assert obj.get_params() == {"value": 2.0}
    (row,) = reg.info()
    assert (row.name, row.distribution, row.version, row.status) == ("ones", "acme-signals", "1.0", "ok")


def test_listing_imports_nothing(site):
    make_distribution(site, "acme-signals", {"ones": "fakeplugins:Ones"})
    reg = registry_over(site)
    assert reg.names() == ["ones"]
    assert "fakeplugins" not in sys.modules


def test_identical_duplicates_collapse(site):
    make_distribution(site / "a", "acme-signals", {"ones": "fakeplugins:Ones"})
    make_distribution(site / "b", "acme-signals", {"ones": "fakeplugins:Ones"})
    eps = [ep for d in metadata.distributions(path=[str(site / "a"), str(site / "b")]) for ep in d.entry_points]
    assert len(eps) == 2
    reg = Registry("signal", entry_points=eps)
    assert reg.get("ones").__name__ == "Ones"
    assert len(reg.info()) == 1


def test_name_clash_names_both_distributions(site):
    make_distribution(site, "acme-signals", {"ones": "fakeplugins:Ones"})
    make_distribution(site, "rival-signals", {"ones": "fakeplugins:OtherOnes", "other": "fakeplugins:Ones"})
    reg = registry_over(site)
    with pytest.raises(PluginClashError) as err:
        reg.get("ones")
    assert "acme-signals" in str(err.value) and "rival-signals" in str(err.value)
    statuses = {(r.distribution, r.status) for r in reg.info() if r.name == "ones"}
    assert statuses == {("acme-signals", "clash"), ("rival-signals", "clash")}


def test_blocking_a_distribution_resolves_a_clash(site, monkeypatch):
    make_distribution(site, "acme-signals", {"ones": "fakeplugins:Ones"})
    make_distribution(site, "rival-signals", {"ones": "fakeplugins:OtherOnes"})
    monkeypatch.setenv("SPECFRAME_BLOCK_PLUGINS", "rival-signals")
    reg = registry_over(site)
    assert reg.get("ones").__name__ == "Ones"
    assert {r.status for r in reg.info()} == {"ok", "blocked"}


def test_blocking_by_name_and_kind_name(site, monkeypatch):
    make_distribution(site, "acme-signals", {"ones": "fakeplugins:Ones"})
    for token in ["ones", "signal:ones", "ACME-signals"]:
        monkeypatch.setenv("SPECFRAME_BLOCK_PLUGINS", f"something, {token}")
        reg = registry_over(site)
        assert reg.names() == []
        with pytest.raises(BlockedPluginError, match="SPECFRAME_BLOCK_PLUGINS"):
            reg.get("ones")
    monkeypatch.setenv("SPECFRAME_BLOCK_PLUGINS", "dictionary:ones")
    assert registry_over(site).names() == ["ones"]


def test_broken_plugin_fails_only_when_used(site):
    make_distribution(site, "broken-signals", {"broken": "no_such_module_xyz:Thing"})
    make_distribution(site, "acme-signals", {"ones": "fakeplugins:Ones"})
    reg = registry_over(site)
    assert reg.names() == ["broken", "ones"]
    assert reg.get("ones").__name__ == "Ones"
    with pytest.raises(PluginLoadError) as err:
        reg.get("broken")
    msg = str(err.value)
    assert "broken-signals" in msg and "broken = no_such_module_xyz:Thing" in msg and "ModuleNotFoundError" in msg
    assert isinstance(err.value.__cause__, ModuleNotFoundError)
    with pytest.raises(PluginLoadError):  # the failure is remembered, not retried silently
        reg.get("broken")
    rows = {r.name: r for r in reg.info()}
    assert rows["broken"].status == "broken" and "ModuleNotFoundError" in rows["broken"].error
    assert rows["ones"].status == "ok"


@pytest.mark.parametrize("value, why", [
    ("fakeplugins:NotASignal", "not a subclass"),
    ("fakeplugins:Misnamed", "declares name"),
    ("fakeplugins:nothing_here", "AttributeError"),
])
def test_invalid_targets_are_broken(site, value, why):
    make_distribution(site, "odd-signals", {"ones": value})
    with pytest.raises(PluginLoadError, match=why):
        registry_over(site).get("ones")


def test_invalid_entry_point_name_is_broken(site):
    make_distribution(site, "odd-signals", {"Bad-Name": "fakeplugins:Ones"})
    with pytest.raises(PluginLoadError, match="must match"):
        registry_over(site).get("Bad-Name")


def test_unknown_name_lists_and_suggests(site):
    make_distribution(site, "acme-signals", {"ones": "fakeplugins:Ones", "twos": "fakeplugins:Ones"})
    with pytest.raises(UnknownPluginError) as err:
        registry_over(site).get("onse")
    msg = str(err.value)
    assert "did you mean 'ones'?" in msg and "available: ones, twos" in msg


def test_create_refuses_unknown_parameters(site):
    make_distribution(site, "acme-signals", {"ones": "fakeplugins:Ones"})
    with pytest.raises(ParameterError, match=r"'valeu' \(did you mean 'value'\?\)"):
        registry_over(site).create("ones", valeu=3)


def test_runtime_registration_and_clash(site):
    make_distribution(site, "acme-signals", {"ones": "fakeplugins:Ones"})
    reg = registry_over(site)
    import fakeplugins

    with pytest.raises(PluginClashError, match="replace=True"):
        reg.register(fakeplugins.Ones)
    reg.register(fakeplugins.OtherOnes, replace=True)
    assert reg.get("ones") is fakeplugins.OtherOnes
    reg.unregister("ones")
    assert reg.get("ones") is fakeplugins.Ones


def test_kind_names_and_aliases():
    assert registry.kind_of("dictionaries") == "dictionary"
    with pytest.raises(ParameterError, match="did you mean 'signal'"):
        registry.names("signl")


def test_installed_builtins_are_registered():
    assert {"graph", "cotangent"} <= set(registry.names("laplacian"))
    rows = {r.name: r for r in registry.info("laplacian")}
    assert rows["graph"].distribution == "specframe" and rows["graph"].status == "ok"


def test_importing_specframe_imports_no_plugin():
    code = textwrap.dedent("""
        import sys
        import specframe
        from specframe import Mesh, Shape
        from specframe.plugin import registry
        names = registry.names("laplacian") + registry.names("signal")
        assert names, "no plugins installed"
        loaded = [m for m in sys.modules if m.startswith(("specframe_", "specframe.spectral.laplacian"))]
        assert not loaded, loaded
        print("ok")
    """)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "ok"


# --- hooks -----------------------------------------------------------------------------------


class Recorder:
    def __init__(self):
        self.calls = []

    from specframe.plugin.hooks import hookimpl

    @hookimpl
    def specframe_mesh_loaded(self, mesh, path):
        self.calls.append(("mesh_loaded", path, mesh.n_vertices))

    @hookimpl
    def specframe_basis_computed(self, shape, basis, laplacian, seconds):
        self.calls.append(("basis_computed", laplacian, basis.k))


@pytest.fixture
def recorder():
    pm = registry.plugin_manager()
    rec = Recorder()
    pm.register(rec)
    yield rec
    pm.unregister(rec)


def test_hooks_are_called(tmp_path, recorder):
    from specframe import Shape
    from specframe.mesh import generators as shapes

    path = shapes.icosphere(1).save(tmp_path / "s.obj")
    Shape(Shape.load(path).mesh, cache=False).eigenbasis(5, laplacian="graph")
    assert recorder.calls[0] == ("mesh_loaded", str(path), 42)
    assert recorder.calls[1][0] == "basis_computed" and recorder.calls[1][2] == 5
    assert recorder.calls[1][1].startswith("graph")


def test_mesh_loaded_fires_for_the_cli_and_studies_not_for_mesh_load(tmp_path, recorder):
    from specframe import Mesh
    from specframe.cli.main import main
    from specframe.mesh import generators as shapes
    from specframe.studies.runner import run_cell

    path = shapes.icosphere(1).save(tmp_path / "s.obj")
    Mesh.load(path)
    assert recorder.calls == []
    assert main(["info", str(path), "--json"]) == 0
    assert recorder.calls == [("mesh_loaded", str(path), 42)]
    main(["info", "gen:icosphere:subdivisions=1", "--json"])
    assert len(recorder.calls) == 1
    run_cell({"mesh": "s", "mesh_source": str(path), "task": "no_such_task", "params": {},
              "pipeline_config": {"dictionary": None, "solver": None}})
    assert recorder.calls[1:] == [("mesh_loaded", str(path), 42)]


def test_broken_hook_plugin_warns_and_others_run(monkeypatch):
    good = metadata.EntryPoint("good", "specframe.plugin.hooks", "specframe.hooks")
    bad = metadata.EntryPoint("bad", "no_such_hook_module_xyz", "specframe.hooks")
    real = metadata.entry_points

    def fake(**kw):
        return [good, bad] if kw.get("group") == "specframe.hooks" else real(**kw)

    from specframe.plugin import hooks

    monkeypatch.setattr(hooks.metadata, "entry_points", fake)
    monkeypatch.setattr(hooks, "_plugin_manager", None)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        pm = registry.plugin_manager()
    assert any("no_such_hook_module_xyz" in str(w.message) for w in caught)
    assert pm.get_plugin("(unknown distribution):good") is not None
    monkeypatch.setattr(hooks, "_plugin_manager", None)


# --- missing built-in plugins -----------------------------------------------------------------


def test_a_missing_built_in_plugin_names_its_distribution():
    empty = Registry("dictionary", entry_points=[])
    with pytest.raises(UnknownPluginError, match=r"^no dictionary 'sgw_mhb': pip install specframe-spectral"):
        empty.create("sgw_mhb")
    with pytest.raises(UnknownPluginError, match="no solver named 'omq'; did you mean 'omp'"):
        Registry("solver").create("omq")


def test_every_installed_built_in_plugin_is_in_the_table():
    from specframe.plugin.known import KNOWN_PLUGINS

    for row in registry.info():
        if row.distribution.startswith("specframe") and row.distribution != "specframe-valence":
            assert row.name in KNOWN_PLUGINS[row.kind], row


def test_a_plugin_declaring_an_unknown_tag_is_refused_when_registered():
    class Misspelt(Signal):
        name = "misspelt_tag"
        summary = "declares a tag that does not exist"
        tags = {"isometry_invariants": True}

        def compute(self, shape):
            return np.zeros(shape.n_vertices)

    with pytest.raises(ValueError, match="unknown tag 'isometry_invariants' \\(did you mean 'isometry_invariant'"):
        Registry("signal", entry_points=[]).register(Misspelt)
