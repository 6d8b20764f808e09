"""The shape of the code (STYLE.md): stage imports point down the pipeline, files and
functions stay short, a command of the command line is thin, the chain of stages is written
once (handlfd.workflow)."""

from __future__ import annotations

import ast
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src" / "handlfd"
#: The pipeline's stages in order: a stage may import itself and the stages before it.
STAGES = (
    "recording",
    "processing",
    "mapping",
    "features",
    "segmentation",
    "skills",
    "generalization",
    "simulation",
    "export",
)
MAX_FILE_LINES = 600
MAX_FUNCTION_LINES = 80

#: A command of the command line parses, calls the workflow and prints.
MAX_COMMAND_LINES = 50


def _sources() -> list[tuple[str, ast.Module, int]]:
    out = []
    for path in sorted(SRC.rglob("*.py")):
        text = path.read_text()
        out.append((path.relative_to(SRC).as_posix(), ast.parse(text), len(text.splitlines())))
    return out


def _stage(rel: str) -> str:
    return rel.split("/")[0] if "/" in rel else rel.removesuffix(".py")


def _imports(tree: ast.Module) -> set[str]:
    """The handlfd packages a module imports, lazily inside functions too."""
    out = set()
    for node in ast.walk(tree):
        names = []
        if isinstance(node, ast.ImportFrom) and node.module:
            names = [node.module]
        elif isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        for name in names:
            parts = name.split(".")
            if parts[0] == "handlfd" and len(parts) > 1:
                out.add(parts[1])
    return out


def _functions(tree: ast.Module) -> list[tuple[str, int]]:
    """(name, lines) of every function, methods and nested ones too (decorators counted)."""
    out = []

    def walk(node: ast.AST, prefix: str) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef):
                start = min([d.lineno for d in child.decorator_list] + [child.lineno])
                name = prefix + child.name
                out.append((name, int(child.end_lineno or child.lineno) - start + 1))
                walk(child, name + ".")
            elif isinstance(child, ast.ClassDef):
                walk(child, prefix + child.name + ".")

    walk(tree, "")
    return out


SOURCES = _sources()


def test_stage_imports_point_down_the_pipeline() -> None:
    upward = {}
    for rel, tree, _ in SOURCES:
        stage = _stage(rel)
        if stage not in STAGES:
            continue
        for target in _imports(tree):
            if target in STAGES and STAGES.index(target) > STAGES.index(stage):
                upward.setdefault((stage, target), []).append(rel)
    assert not upward, f"imports from a stage to a later one: {upward}"


def test_the_simulation_takes_a_program_and_nothing_upstream() -> None:
    for rel, tree, _ in SOURCES:
        if _stage(rel) == "simulation":
            got = _imports(tree) & {"processing", "segmentation", "synth", "features", "mapping"}
            assert not got, f"{rel} imports {got}"


def test_no_stage_chains_the_stages_again() -> None:
    """process -> segment -> program is the workflow's; a stage calls at most its own."""
    chain = {"process", "segment_demonstration", "program_from_demonstration", "attach_motions"}
    for rel, tree, _ in SOURCES:
        if _stage(rel) == "workflow":
            continue
        called = {
            node.func.id if isinstance(node.func, ast.Name) else node.func.attr
            for node in ast.walk(tree)
            if isinstance(node, ast.Call)
            and isinstance(node.func, ast.Name | ast.Attribute)
            and not (
                isinstance(node.func, ast.Attribute)
                and isinstance(node.func.value, ast.Name)
                and node.func.value.id == "workflow"
            )
        }
        used = called & chain
        assert len(used) <= 1, f"{rel} chains {sorted(used)}: call handlfd.workflow"


def test_files_and_functions_stay_short() -> None:
    files = {rel: n for rel, _, n in SOURCES if n > MAX_FILE_LINES}
    assert not files, f"files over {MAX_FILE_LINES} lines: {files}"
    functions = {
        f"{rel}:{name}": n
        for rel, tree, _ in SOURCES
        for name, n in _functions(tree)
        if n > MAX_FUNCTION_LINES
    }
    assert not functions, f"functions over {MAX_FUNCTION_LINES} lines: {functions}"


def _is_command(node: ast.FunctionDef) -> bool:
    """Whether a function is registered as a command (``@app.command(...)``)."""
    for d in node.decorator_list:
        call = d.func if isinstance(d, ast.Call) else d
        if isinstance(call, ast.Attribute) and call.attr == "command":
            return True
    return False


def test_a_command_is_thin() -> None:
    commands = {}
    for rel, tree, _ in SOURCES:
        if not rel.startswith("cli/"):
            continue
        for node in ast.walk(tree):
            if isinstance(node, ast.FunctionDef) and _is_command(node):
                start = min(d.lineno for d in node.decorator_list)
                commands[f"{rel}:{node.name}"] = int(node.end_lineno or 0) - start + 1
    assert len(commands) >= 20, f"found only {sorted(commands)}: is the walk right?"
    long = {k: n for k, n in commands.items() if n > MAX_COMMAND_LINES}
    assert not long, f"commands over {MAX_COMMAND_LINES} lines: {long}"
