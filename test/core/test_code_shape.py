"""The shape issue 19 asks of the project's own code (msfi_core, msfi_ros): no function longer than
80 lines, none with more than 10 parameters (15 for compiled kernels, which pass their state as
named records instead: model/legs.py Sweep and Work, model/layout.py SWEEP)."""
import ast

from conftest import ROOT

MAX_LINES = 80
MAX_PARAMS = 10
MAX_PARAMS_COMPILED = 15


def _functions():
    for package in ("msfi_core", "msfi_ros"):
        for path in sorted((ROOT / package).rglob("*.py")):
            tree = ast.parse(path.read_text(), filename=str(path))
            for node in ast.walk(tree):
                if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    yield path.relative_to(ROOT), node


def _params(node) -> int:
    a = node.args
    names = [x.arg for x in a.posonlyargs + a.args + a.kwonlyargs]
    return len(names) - (1 if names and names[0] in ("self", "cls") else 0)


def _compiled(node) -> bool:
    return any("njit" in ast.unparse(d) or "jit" == ast.unparse(d).split("(")[0].split(".")[-1]
               for d in node.decorator_list)


def test_no_function_is_longer_than_80_lines():
    long = [f"{p}:{n.lineno} {n.name} ({n.end_lineno - n.lineno + 1} lines)" for p, n in _functions()
            if n.end_lineno - n.lineno + 1 > MAX_LINES]
    assert not long, long


def test_no_function_takes_more_than_10_parameters_or_15_compiled():
    many = [f"{p}:{n.lineno} {n.name} ({_params(n)})" for p, n in _functions()
            if _params(n) > (MAX_PARAMS_COMPILED if _compiled(n) else MAX_PARAMS)]
    assert not many, many


def test_the_checker_sees_a_long_function_and_a_compiled_one():
    names = {n.name: n for _, n in _functions()}
    assert _compiled(names["tpc_sweep"]) and not _compiled(names["verify_plan"])
    assert _params(names["tpc_sweep"]) == 14
