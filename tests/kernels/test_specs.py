"""The kernel specs' table (``kernels.specs``) and the house style of the modules it builds from."""

import ast
import inspect

import pytest

from cameo_mcmc.kernels import specs
from cameo_mcmc.kernels.specs import KERNELS


def _builder(spec):
    """The public function behind a spec's builder (the pm/mcwm and pt-* wrappers call one)."""
    fn = spec.build
    if fn.__name__ in ("<lambda>", "_pm", "_mcwm"):
        return {"pm": "mcwm", "mcwm": "mcwm"}.get(spec.name) or "tempered"
    return fn.__name__


@pytest.mark.parametrize("name", KERNELS)
def test_every_kernel_module_has_all_after_its_imports_and_a_numpydoc_builder(name):
    """BlackJAX's layout: ``__all__`` right after the imports, and the builder a user calls
    documented with numpydoc Parameters and Returns. Fails on a kernel module that grew an
    ``__all__`` at its bottom again or a builder documented in prose only."""
    spec = specs.get(name)
    fn_name = _builder(spec)
    module = inspect.getmodule(spec.build) if fn_name == spec.build.__name__ else None
    if module is None:
        module = inspect.getmodule({"mcwm": specs.mcwm, "tempered": specs.tempered}[fn_name])
    body = ast.parse(inspect.getsource(module)).body
    imports = [i for i, n in enumerate(body) if isinstance(n, (ast.Import, ast.ImportFrom))]
    at = [i for i, n in enumerate(body) if isinstance(n, ast.Assign) and any(getattr(t, "id", "") == "__all__"
                                                                              for t in n.targets)]
    assert at == [max(imports) + 1], f"{module.__name__}: __all__ must follow the imports"
    doc = inspect.getdoc(getattr(module, fn_name))
    assert "Parameters\n----------" in doc and "Returns\n-------" in doc, f"{module.__name__}.{fn_name}"


def _kernel_modules():
    import importlib
    import pkgutil

    import cameo_mcmc.kernels as package

    return [importlib.import_module(f"{package.__name__}.{m.name}") for m in pkgutil.iter_modules(package.__path__)]


def test_every_module_in_kernels_documents_its_public_api_in_numpydoc():
    """Every function in a ``kernels/`` module's ``__all__`` (defined there) has numpydoc
    Parameters and Returns sections, every class (States, Infos, configs) an Attributes or
    Parameters section, and ``__all__`` follows the imports. Fails on a new public helper
    documented in prose only, or an Info type whose fields are not listed."""
    missing = []
    for module in _kernel_modules():
        body = ast.parse(inspect.getsource(module)).body
        imports = [i for i, n in enumerate(body) if isinstance(n, (ast.Import, ast.ImportFrom))]
        at = [i for i, n in enumerate(body) if isinstance(n, ast.Assign)
              and any(getattr(t, "id", "") == "__all__" for t in n.targets)]
        assert at == [max(imports) + 1], f"{module.__name__}: __all__ must follow the imports"
        for name in module.__all__:
            obj = getattr(module, name)
            if getattr(obj, "__module__", None) != module.__name__:
                continue  # a re-export, or a constant
            doc = inspect.getdoc(obj) or ""
            if inspect.isfunction(obj) and not ("Parameters\n----------" in doc and "Returns\n-------" in doc):
                missing.append(f"{module.__name__}.{name}")
            elif inspect.isclass(obj) and not ("Attributes\n----------" in doc or "Parameters\n----------" in doc):
                missing.append(f"{module.__name__}.{name}")
    assert not missing, missing


def test_specs_say_what_the_built_kernels_are():
    """A spec's population flag, phases and hyperparameters are the built kernel's: the table
    cannot drift from the code it describes (a kernel made population without its spec saying
    so would be sharded and checked as a per-chain one)."""
    from cameo_mcmc import models
    from cameo_mcmc.kernels.base import is_population

    model = models.get("cliff")
    for name, spec in specs.SPECS.items():
        extra = dict(num_levels=2) if "num_levels" in spec.hyperparameters else {}
        algo = spec.build(model, num_episodes=2, **extra)
        assert specs.spec_of(algo).population == is_population(algo), name
        given = set(algo.hyperparameters) - {"explore_steps_given", "refresh_current", "betas", "num_levels",
                                             "reference_power", "reference", "de_scale", "jitter", "jump_probability"}
        assert given <= set(specs.spec_of(algo).hyperparameters), (name, given - set(spec.hyperparameters))


def test_kernel_functions_are_short_and_the_info_core_is_composed():
    """No function in ``kernels/`` over 60 lines, and every kernel's Info type, written in its
    module's source where a reader and a type checker see it, begins with ``KernelInfo``'s eight
    fields in their order and types. Fails on an Info whose core drifts (a field renamed, moved or
    retyped: ``core`` would read another field) or a function grown past a screen."""
    import pathlib

    from cameo_mcmc.kernels import base

    for path in sorted(pathlib.Path(base.__file__).parent.glob("*.py")):
        src = path.read_text()
        for node in ast.walk(ast.parse(src)):
            if isinstance(node, ast.FunctionDef):
                assert node.end_lineno - node.lineno + 1 <= 60, f"{path.name}:{node.name}"
    from cameo_mcmc.kernels import cameo, novelty_cameo, parallel_tempering, pseudo_marginal

    for info in (cameo.CAMEOInfo, novelty_cameo.NoveltyCAMEOInfo, parallel_tempering.TemperingInfo,
                 pseudo_marginal.PseudoMarginalInfo):
        assert info._fields[:len(base.CORE_FIELDS)] == base.CORE_FIELDS, info.__name__
        assert [info.__annotations__[f] for f in base.CORE_FIELDS] == \
            [base.KernelInfo.__annotations__[f] for f in base.CORE_FIELDS], info.__name__
        doc = inspect.getdoc(info)
        assert "Attributes\n----------" in doc and all(f in doc for f in info._fields), info.__name__


def test_the_cli_common_module_names_no_kernel():
    """``cli/common.py`` reads the specs (flags, phases, ladders) and keeps no protocol of one
    kernel: no string constant there is a kernel's name or a ``pt-`` prefix. Fails when a
    kernel-specific branch comes back into the CLI's shared code."""
    from cameo_mcmc.cli import common

    consts = {n.value for n in ast.walk(ast.parse(inspect.getsource(common)))
              if isinstance(n, ast.Constant) and isinstance(n.value, str)}
    assert not consts & set(KERNELS) and not any(c.startswith("pt-") for c in consts), consts & set(KERNELS)


def test_a_kernel_rebuilt_keeps_its_other_hyperparameters():
    """``specs.rebuilt`` (what ``sample(engine=)`` and the fitted exploration use) changes what it
    is given and keeps the rest as recorded; a prior given as a function cannot be rebuilt from the
    record and says so in one line. Bugs: a rebuild falling back to the model's defaults (N = 3
    back to 5), or a raw error deep in the builder for the function prior."""
    from cameo_mcmc import models

    model = models.get("cartpole")
    again = specs.rebuilt(model.algorithm("pm", num_episodes=3, prior="normal:2"), temperature=7.0)
    assert (again.hyperparameters["num_episodes"], again.hyperparameters["temperature"]) == (3, 7.0)
    assert again.hyperparameters["prior"] == "normal:2"
    pm = model.algorithm("pm")
    assert specs.rebuilt(pm, temperature=7.0) is specs.rebuilt(pm, temperature=7.0)  # compiled once, reused
    own = model.algorithm("pm", prior=lambda theta: -0.5 * (theta ** 2).sum())
    with pytest.raises(ValueError, match="not a spec string") as err:
        specs.rebuilt(own, temperature=7.0)
    assert "\n" not in str(err.value)
