"""The input hash covers exactly the package files generation reads (GENERATION_FILES)."""

import json
import os
import shutil
import subprocess
import sys
import tempfile
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from helpers import MODELS, REPO  # noqa: E402

from codegen.generate import GENERATION_FILES  # noqa: E402

# Runs `python -m codegen generate` in-process, then prints the codegen modules it loaded.
PROBE = """
import json, runpy, sys
sys.argv = ["codegen", "generate", "--model", sys.argv[1], "--out", sys.argv[2], "--quiet"]
try:
    runpy.run_module("codegen", run_name="__main__", alter_sys=True)
except SystemExit as e:
    assert not e.code, e.code
files = sorted({m.__file__ for k, m in sys.modules.items()
                if (k == "codegen" or k.startswith("codegen.")) and getattr(m, "__file__", None)})
print(json.dumps(files))
"""


class HashScope(unittest.TestCase):
    def test_generation_reads_only_the_listed_files(self):
        out = tempfile.mkdtemp(prefix="codegen_scope_")
        model = os.path.join(MODELS, "double_integrator.py")
        env = dict(os.environ, PYTHONPATH=REPO, PYTHONDONTWRITEBYTECODE="1")
        res = subprocess.run([sys.executable, "-c", PROBE, model, out], cwd=REPO, env=env,
                             capture_output=True, text=True)
        self.assertEqual(res.returncode, 0, res.stderr)
        loaded = {os.path.basename(f) for f in json.loads(res.stdout.strip().splitlines()[-1])}
        self.assertTrue(loaded, "no codegen module loaded")
        self.assertLessEqual(loaded, set(GENERATION_FILES),
                             f"generation imports files outside GENERATION_FILES: {loaded - set(GENERATION_FILES)}")

    def test_editing_tests_readme_or_ipopt_keeps_the_hash(self):
        tmp = tempfile.mkdtemp(prefix="codegen_hash_")
        shutil.copytree(os.path.join(REPO, "codegen"), os.path.join(tmp, "codegen"),
                        ignore=shutil.ignore_patterns("__pycache__"))
        model = os.path.join(MODELS, "double_integrator.py")
        code = ("import sys; from codegen.generate import input_hash; "
                "print(input_hash([sys.argv[1]], sys.argv[2]))")
        env = dict(os.environ, PYTHONPATH=tmp, PYTHONDONTWRITEBYTECODE="1")

        def digest():
            res = subprocess.run([sys.executable, "-c", code, model, MODELS], env=env,
                                 capture_output=True, text=True, cwd=tmp)
            self.assertEqual(res.returncode, 0, res.stderr)
            return res.stdout.strip()

        before = digest()
        for rel in ("README.md", "MANIFEST.md", "ipopt.py", os.path.join("tests", "helpers.py")):
            with open(os.path.join(tmp, "codegen", rel), "a") as fh:
                fh.write("\n# edited\n")
        self.assertEqual(digest(), before)
        with open(os.path.join(tmp, "codegen", "ocp.py"), "a") as fh:
            fh.write("\n# edited\n")
        self.assertNotEqual(digest(), before)


if __name__ == "__main__":
    unittest.main()
