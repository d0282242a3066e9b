"""The command line's kernel options (``kernels.options``): derived from the specs, not typed twice."""

import pathlib
import re

import pytest

from cameo_mcmc.cli import build_parser
from cameo_mcmc.kernels import options, specs
from cameo_mcmc.kernels.options import Option

# the run command's own arguments and the model's (not a kernel's hyperparameters)
RUN_OWN = {"help", "model", "solved_threshold", "env_params", "kernel", "chains", "steps", "seed", "out", "force",
           "checkpoint_every", "resume", "no_compare", "no_progress", "preset", "prior", "pit"}


def test_an_option_no_kernel_takes_is_refused():
    """A flag left behind when a kernel stops taking its hyperparameter (or a typo in the table)
    fails at import, naming it; a flag spelled twice too."""
    options.check_options()
    with pytest.raises(RuntimeError, match="bogus"):
        options.check_options(options.OPTIONS + (Option("bogus", "a planted orphan", int),))
    with pytest.raises(RuntimeError, match="particles"):
        options.check_options(options.OPTIONS + (Option("particle_count", "twice", int, flag="particles", sets="num_particles"),))


def test_the_run_parser_has_exactly_the_table_s_options():
    """``cameo-mcmc run``'s kernel flags are the table's, spelled as ``flag_of`` spells them in
    errors: fails when a flag is added to the parser by hand (a second list) or dropped."""
    run = next(a for a in build_parser()._subparsers._group_actions[0].choices.values() if a.prog.endswith(" run"))
    dests = {a.dest: a.option_strings for a in run._actions}
    assert set(dests) - RUN_OWN == set(options.names())
    for name in options.names():
        assert options.flag_of(name) in dests[name]


def test_an_option_s_help_names_the_kernels_that_take_it():
    """The help's kernel list is derived from the specs: ``--particles`` is smc's, ``--max-drift``
    langevin's, ``--temperature`` everyone's (no list). Fails when the help's list is typed by hand
    and drifts from who takes the hyperparameter."""
    helps = {o.name: options.argparse_kwargs(o)["help"] for o in options.OPTIONS}
    assert helps["num_particles"].startswith("smc: ")
    assert helps["max_drift"].startswith("langevin: ")
    assert helps["aggregation"].startswith("cameo-paper, pt-cameo: ")
    assert not helps["temperature"].startswith(tuple(specs.SPECS))
    for o in options.OPTIONS:
        for kernel in options.for_kernels(o):
            assert o.sets == options.LADDER or o.like or o.hyperparameter in specs.SPECS[kernel].hyperparameters


BUILDERS = {"cameo_model": ["cameo-paper"], "differential_evolution": ["de"], "langevin": ["langevin"],
            "mcwm": ["pm", "mcwm"], "novelty_model": ["cameo-novelty"], "smc_model": ["smc"],
            "tempered_model": ["pt-pm", "pt-mcwm", "pt-cameo"]}
SET_BY_WRAPPER = {"mcwm": {"refresh_current"}}  # specs._pm / _mcwm set it, the user does not


@pytest.mark.parametrize("module", sorted(BUILDERS))
def test_a_builder_reads_only_hyperparameters_its_spec_takes(module):
    """Walks each kernel builder's source for ``h["NAME"]``: every name it reads is one its spec
    lists (so a user can set it, ``merge`` fills its default and the CLI's checks know it). Fails
    when a builder starts reading a hyperparameter that no table has."""
    import cameo_mcmc.kernels as k

    src = (pathlib.Path(k.__file__).parent / f"{module}.py").read_text()
    read = set(re.findall(r'\bh\["([a-z_]+)"\]', src))
    takes = set().union(*[specs.SPECS[n].hyperparameters for n in BUILDERS[module]])
    assert read, module
    assert read - takes - SET_BY_WRAPPER.get(module, set()) == set()


def _name_lists(root: pathlib.Path):
    """Every tuple, list or set literal of two or more strings in the package's source (``__all__``
    aside): ``(file:line, [strings])``."""
    import ast

    for path in sorted(root.rglob("*.py")):
        tree = ast.parse(path.read_text())
        exports = {id(n.value) for n in ast.walk(tree) if isinstance(n, ast.Assign)
                   and any(isinstance(t, ast.Name) and t.id == "__all__" for t in n.targets)}
        for node in ast.walk(tree):
            if isinstance(node, (ast.Tuple, ast.List, ast.Set)) and id(node) not in exports:
                strings = [e.value for e in node.elts if isinstance(e, ast.Constant) and isinstance(e.value, str)]
                if len(strings) >= 2 and len(strings) == len(node.elts):
                    yield f"{path.relative_to(root.parent)}:{node.lineno}", strings


def test_no_hyperparameter_or_kernel_name_is_listed_twice():
    """Walks the package's source: a hyperparameter's name is in at most one literal list of
    hyperparameter names (each kernel's list is a sum of ``hyperparameters``' groups and its own
    names), and no literal lists three or more kernel names (``KERNELS`` is ``tuple(SPECS)``).
    Fails when a second list is typed (a CLI list of flags, a kernel's copy of
    the shared names) and can drift from the first."""
    import cameo_mcmc

    hypers = {k for s in specs.SPECS.values() for k in s.hyperparameters}
    where: dict[str, list[str]] = {}
    registries = []
    for loc, strings in _name_lists(pathlib.Path(cameo_mcmc.__file__).parent):
        if all(s in hypers for s in strings):
            for s in strings:
                where.setdefault(s, []).append(loc)
        if len(strings) >= 3 and all(s in specs.SPECS for s in strings):
            registries.append(loc)
    assert {k: v for k, v in where.items() if len(v) > 1} == {}
    assert registries == []
    assert specs.KERNELS == tuple(specs.SPECS)
