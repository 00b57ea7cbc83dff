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
        "for name in ('graspopt.synthesis', 'graspopt.synthesize', 'graspopt.refine'):\n"
        "    sys.modules[name] = None  # any import of them raises ImportError\n"
        "from graspopt import verify\n"
        f"code = verify.main([{str(EXAMPLE)!r}, '--out', {str(out)!r}, '--quiet'])\n"
        "sys.exit(code)\n"
    )
    completed = subprocess.run([sys.executable, "-c", script], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert completed.returncode == 0, completed.stderr[-2000:]
    assert len(out.read_text().splitlines()) == 4
