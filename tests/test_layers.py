"""The layers: the yardstick (verification, metrics) stands apart from the program it grades."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "docs" / "examples" / "grasps.jsonl"


def test_verify_runs_with_the_grasp_program_modules_unavailable(tmp_path):
    """Verification and metrics must not need the synthesis program: block its modules and verify."""
    out = tmp_path / "verified.jsonl"
    script = (
        "import sys\n"
        "for name in ('graspopt.synthesis', 'graspopt.attempt', 'graspopt.synthesize', 'graspopt.refine', 'graspopt.workbench'):\n"
        "    sys.modules[name] = None  # any import of them raises ImportError\n"
        "from graspopt import verify\n"
        f"code = verify.main([{str(EXAMPLE)!r}, '--out', {str(out)!r}, '--quiet'])\n"
        "sys.exit(code)\n"
    )
    completed = subprocess.run([sys.executable, "-c", script], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert completed.returncode == 0, completed.stderr[-2000:]
    assert len(out.read_text().splitlines()) == 4


def _imported_modules(path: Path) -> set[str]:
    """Every module a source file imports (at any depth: top level or inside functions)."""
    import ast

    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
            names.update(f"{node.module}.{alias.name}" for alias in node.names)
    return names


def _violations(files, forbidden: tuple[str, ...]) -> dict[str, list[str]]:
    found = {}
    for path in files:
        bad = sorted(n for n in _imported_modules(path) if any(n == f or n.startswith(f + ".") for f in forbidden))
        if bad:
            found[str(path.relative_to(ROOT))] = bad
    return found


def test_the_drake_core_never_imports_the_front_end_or_torch():
    files = sorted((ROOT / "graspopt").rglob("*.py"))
    assert len(files) > 20
    assert _violations(files, ("llm_frontend", "torch", "transformers")) == {}


YARDSTICK = ("verification", "protocols", "metrics", "force_closure", "evaluate", "verify", "primitives", "acceptance", "scenecache")
PROGRAM = ("graspopt.synthesis", "graspopt.attempt", "graspopt.synthesize", "graspopt.refine", "graspopt.refine_starts",
           "graspopt.workbench")


def test_the_yardstick_never_imports_the_program_it_grades():
    files = [ROOT / "graspopt" / f"{name}.py" for name in YARDSTICK]
    assert all(path.is_file() for path in files)
    assert _violations(files, PROGRAM) == {}


GROUND = ("record", "fileio", "cli", "configfile", "provenance", "scheduler", "batch")
YARDSTICK_MODULES = tuple(f"graspopt.{name}" for name in YARDSTICK)


def test_the_ground_imports_neither_the_yardstick_nor_the_program():
    """The scheduler runs any function and the config loader builds any dataclass: neither knows
    what synthesis or verification is."""
    files = [ROOT / "graspopt" / f"{name}.py" for name in GROUND]
    assert all(path.is_file() for path in files)
    assert _violations(files, PROGRAM + YARDSTICK_MODULES + ("graspopt.verification", "graspopt.scene")) == {}
