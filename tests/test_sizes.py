"""The package's rooms stay their size: no module over 400 lines, no function over 80."""

import ast
import pathlib

import cameo_mcmc

ROOT = pathlib.Path(cameo_mcmc.__file__).parent
PACKAGE = [ROOT, ROOT.parent / "models", ROOT.parent / "diagnostics"]


def test_no_module_over_400_lines_and_no_function_over_80():
    """Fails on a module that has grown a second concept (the SMC kernel with its mutation and its
    data in one file was 652 lines) or a function that does several jobs at once (the driver's
    ``sample`` handling phases, sharding, checkpoints and sinks was 136): split it, one concept a
    module. A function's length counts its docstring."""
    too_long = []
    for folder in PACKAGE:
        for path in sorted(folder.rglob("*.py")):
            src = path.read_text()
            if src.count("\n") > 400:
                too_long.append(f"{path.name}: {src.count(chr(10))} lines")
            for node in ast.walk(ast.parse(src)):
                if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and node.end_lineno - node.lineno >= 80:
                    too_long.append(f"{path.name}:{node.name}: {node.end_lineno - node.lineno + 1} lines")
    assert not too_long, too_long
