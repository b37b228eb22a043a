"""Every Python example of the README and docs/ runs as written.

The blocks of one page run in order, as a reader would run them, in one
namespace and a scratch folder, where ``ee`` is the package, ``data`` (which
most blocks take as given) is a small instance, also saved as ``instance.json``,
and ``runs/mine/best.pt`` is a copy of the shipped policy. Only the blocks' time
limits and sample counts are cut to what a test can afford (and a CP-TSN solve
with no limit is given one); the code is the docs'. The "adding a solver" example has tests of its own (test_solvers_doc.py).
"""

from __future__ import annotations

import re
import shutil
import textwrap
import warnings
from pathlib import Path

import pytest
from helpers import two_bs

import evrp_eps as ee

ROOT = Path(__file__).resolve().parents[2]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]

# (pattern, replacement): long limits and sample counts made short
SHORTER = [(r"MaxRuntime\(\d+(\.\d+)?\)", "MaxRuntime(0.5)"),
           # (no limit: CP-TSN's 30 minutes; a whole-instance model at 0.1 h ran 17 s)
           (r"decompose=False\)\)", "decompose=False), stop=ee.MaxRuntime(0.5))"),
           (r"time_limit_s=\d+", "time_limit_s=5"),
           (r"samples=12800", "samples=64"),
           (r"samples=1280", "samples=32")]


def python_blocks(doc: Path) -> list[str]:
    """The ```python blocks of one page, indented ones (in lists) included."""
    found = re.findall(r"^([ \t]*)```python\n(.*?)^\1```", doc.read_text(), flags=re.S | re.M)
    return [textwrap.dedent(code) for _, code in found
            if "@ee.register" not in code]


PAGES = [doc for doc in DOCS if python_blocks(doc)]


def test_the_docs_hold_python_examples():
    # (the pattern above still finds them: a block it missed would go untested)
    counts = {str(doc.relative_to(ROOT)): len(python_blocks(doc)) for doc in PAGES}
    assert counts == {"README.md": 1, "docs/cp-tsn.md": 1, "docs/rl.md": 1,
                      "docs/simulator.md": 1, "docs/solvers.md": 4}


@pytest.mark.parametrize("doc", PAGES, ids=lambda doc: str(doc.relative_to(ROOT)))
def test_the_examples_of_a_page_run(doc, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    data = two_bs(6.0)
    ee.write(data, tmp_path / "instance.json")
    policy = tmp_path / "runs" / "mine" / "best.pt"
    policy.parent.mkdir(parents=True)
    shutil.copy(ROOT / "src" / "evrp_eps" / "data" / "policy-expert.pt", policy)
    namespace = {"ee": ee, "data": data, "__name__": "doc_example"}
    for n, code in enumerate(python_blocks(doc), 1):
        for pattern, replacement in SHORTER:
            code = re.sub(pattern, replacement, code)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # (a first solve may warn that it compiled)
            exec(compile(code, f"{doc.name} block {n}", "exec"), namespace)
        # a block that solves leaves a result that replays to its metrics
        result = namespace.get("result")
        if isinstance(result, ee.Result):
            assert ee.replay(namespace["data"], result.plan).metrics == result.metrics
