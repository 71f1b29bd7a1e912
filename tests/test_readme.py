"""Every Python block of the README runs as written (the BenchMARL sketch is only compiled: BenchMARL cannot
share this environment)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"
BLOCKS = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.DOTALL)

# imports a block needs beyond the core install -> the module that must be importable to run it
NEEDS = {"torchrl": "torchrl", "supersuit_recipe": "supersuit", "cg_vec_env": "stable_baselines3"}


def _params():
    for i, code in enumerate(BLOCKS):
        first = code.strip().splitlines()[0]
        marks = [pytest.mark.slow] if "model.learn(" in code else []
        yield pytest.param(code, marks=marks, id=f"block{i}-{first[:40]}")


def test_the_readme_has_the_blocks_we_expect():
    text = "\n".join(BLOCKS)
    for snippet in ("aii_v0.parallel_env", "PettingZooWrapper(hct_v0.parallel_env(), use_mask=True, done_on_any=False)",
                    "supersuit_vec_env(", "gymnasium.make(\"cg_agent/HCT-CG-v0\"", "class HCTTask(TaskClass)"):
        assert snippet in text, snippet


@pytest.mark.filterwarnings("ignore:PettingZoo in TorchRL is tested using version")
@pytest.mark.parametrize("code", list(_params()))
def test_block_runs(code):
    compiled = compile(code, str(README), "exec")
    if "benchmarl" in code:
        return  # compiled only
    for key, module in NEEDS.items():
        if key in code:
            pytest.importorskip(module)
    if "torch" in code or "cg_vec_env" in code or "PPO(" in code:
        import torch

        threads = torch.get_num_threads()
        torch.set_num_threads(1)
        try:
            exec(compiled, {"__name__": "readme"})
        finally:
            torch.set_num_threads(threads)
    else:
        exec(compiled, {"__name__": "readme"})
