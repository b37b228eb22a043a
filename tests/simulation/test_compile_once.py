"""Regression (first-use compile time): kernels receive one type of episode index.

Numba compiles a kernel once per argument type, and every entry point inlines
the whole simulator. A ``prange`` index is ``uint64`` and a literal ``0`` is its
own type, so passing either as the episode index compiled the simulator up to
three times more (237 s of first-use compile for every solver against 188 s
once fixed, ``benchmarks/compile_time.py``, AMD EPYC, 2 cores).
"""

from __future__ import annotations

import re
from pathlib import Path

import evrp_eps

SRC = Path(evrp_eps.__file__).resolve().parent
KERNEL_CALL = re.compile(r"\b(?:K\.)?(apply_action|advance|is_visitable|copy_episode|"
                         r"reset_episode|fill_mask|saving_choice)\((?:inst, )?st, (-?\d+)\b")


def sources():
    return sorted(SRC.rglob("*.py"))


def test_every_prange_loop_binds_an_int64_episode_index():
    loops = 0
    for path in sources():
        lines = path.read_text().splitlines()
        for n, line in enumerate(lines):
            if re.search(r"for \w+ in prange\(", line):
                loops += 1
                var = re.search(r"for (\w+) in prange", line).group(1)
                assert f"e = np.int64({var})" in lines[n + 1], (
                    f"{path.name}:{n + 1}: a prange loop whose index reaches the kernels "
                    f"as uint64; bind 'e = np.int64({var})' first")
    assert loops >= 10  # (the check found the loops it is about)


def test_no_kernel_is_called_with_a_literal_episode_index():
    for path in sources():
        for n, line in enumerate(path.read_text().splitlines(), start=1):
            m = KERNEL_CALL.search(line)
            assert m is None, f"{path.name}:{n}: {m.group(1)} called with episode {m.group(2)}"


def test_the_check_catches_what_it_is_about():
    assert KERNEL_CALL.search("        K.apply_action(inst, st, 0, decisions[j])")
    assert KERNEL_CALL.search("    K.copy_episode(st, 0, snaps, offset + j)")
    assert not KERNEL_CALL.search("        K.apply_action(inst, st, e, decisions[j])")
