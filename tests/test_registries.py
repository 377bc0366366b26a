"""Every registry of dvf has one shape (dvf.registry.Registry), checked here once for all."""

import pytest

from dvf import observables, profiles, templates
from dvf.check import catalogue
from dvf.errors import InputError
from dvf.registry import Registry
from dvf.solvers import SOLVERS

REGISTRIES = {"solvers": SOLVERS, "profile kinds": profiles.KINDS,
              "observables": observables.BY_NAME, "compared solvers": catalogue.COMPARE,
              "scene templates": templates.SCENES, "sweep templates": templates.SWEEPS}


@pytest.fixture(params=sorted(REGISTRIES))
def registry(request):
    return REGISTRIES[request.param]


def test_entries_are_named_and_described_in_one_line(registry):
    assert isinstance(registry, Registry) and len(registry) > 0
    assert len(set(registry)) == len(registry)
    for name in registry:
        entry = registry[name]
        assert entry.name == name
        assert entry.description and "\n" not in entry.description
        assert len(entry.description) <= 100, entry.description
        assert registry.get(name) is entry  # loaded once, the same object after
    assert registry.describe() == [f"{n}: {registry[n].description}" for n in registry]


def test_an_unknown_name_is_refused_with_the_valid_ones_and_the_closest(registry):
    first = next(iter(registry))
    typo = first[:-1] + ("x" if first[-1] != "x" else "y")
    with pytest.raises(InputError) as err:
        registry.get(typo, key="some.key")
    assert err.value.key == "some.key"
    message = str(err.value)
    assert f"did you mean {first}?" in message and all(n in message for n in registry)
    with pytest.raises(ValueError, match="valid: "):
        registry.get(typo)
    with pytest.raises(KeyError):
        registry[typo]
    assert typo not in registry


def test_the_compared_solvers_are_registered_solvers():
    assert set(catalogue.COMPARE) <= set(SOLVERS) - {"event"}


def test_a_registry_by_module_path_loads_on_first_use_and_checks_the_name():
    lazy = Registry("solver", paths={"event": "dvf.solvers.event:SOLVER",
                                     "exact": "dvf.solvers.event:SOLVER"})
    assert lazy.loaded() == {} and list(lazy) == ["event", "exact"]
    assert lazy["event"] is SOLVERS["event"]
    assert list(lazy.loaded()) == ["event"]
    with pytest.raises(RuntimeError, match="registered as 'exact'"):
        lazy["exact"]


def test_a_name_registered_twice_is_refused():
    entry = profiles.KINDS["white"]
    with pytest.raises(ValueError, match="registered twice"):
        Registry("kind", (entry, entry))
