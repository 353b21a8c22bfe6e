"""The house rules, checked on the source (nothing is imported): no import cycle, the physics
below the families, no module that predicts lines importing the plotting module, no module over
about 700 lines, the component vocabulary spelled once. experiments/import_graph.py prints the
graph these read."""

import importlib.util
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
_spec = importlib.util.spec_from_file_location("import_graph", ROOT / "experiments/import_graph.py")
import_graph = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(import_graph)

PHYSICS = (
    "_geometry _hertz _ball _bearing _rotor _operating_point _waviness _frequencies _model "
    "_dynamics _linear _spectrum"
).split()


def _graph():
    return import_graph.graph(ROOT / "bearingjax")


def test_no_import_cycle():
    names, top, _, _ = _graph()
    assert import_graph.cycles(names, top) == []


def test_physics_does_not_import_the_families_or_the_edges():
    names, top, deferred, _ = _graph()
    for mod in PHYSICS:
        deps = top.get(f"bearingjax.{mod}", set()) | deferred.get(f"bearingjax.{mod}", set())
        bad = [
            d
            for d in deps
            if d.startswith(("bearingjax._montecarlo", "bearingjax._identify"))
            or d.endswith(("_cli", "_commands", "_study", "_readers", "_peaks", "_ross"))
        ]
        assert not bad, f"{mod} imports {bad}"


def test_line_prediction_does_not_import_the_labelling_module():
    names, top, deferred, _ = _graph()
    for mod in names:
        if mod.startswith(("bearingjax._montecarlo", "bearingjax._identify")):
            deps = top.get(mod, set()) | deferred.get(mod, set())
            assert "bearingjax._peaks" not in deps, mod


def test_modules_are_small_enough_to_read_in_one_sitting():
    long = {
        str(p.relative_to(ROOT)): n
        for p in (ROOT / "bearingjax").rglob("*.py")
        if (n := len(p.read_text().splitlines())) > 700
    }
    assert not long, long


def test_component_names_are_spelled_in_the_vocabulary_only():
    """A new waviness component touches _waviness (its field, vocabulary and physics), the
    contact perturbation it drives (_bearing) and its distribution law: nothing else spells a
    component's name."""
    _, _, _, spell = _graph()
    allowed = {"_waviness", "_bearing", "_montecarlo.distributions", "_reference"}
    assert {m.removeprefix("bearingjax.") for m in spell} <= allowed, spell


def test_benchmarks_provenance_runs():
    # Every benchmark prints this header first: a broken import here breaks all of them.
    import sys

    sys.path.insert(0, str(ROOT / "experiments"))
    try:
        import _bench
    finally:
        sys.path.pop(0)
    prov = _bench.provenance()
    assert prov["cpus"] >= 1 and isinstance(prov["xla_cpu_tuning"], str)
    assert "jax" in _bench.header("x", prov)
