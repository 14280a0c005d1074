"""The README's "Using pclast_lite" example must run as written."""

import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_usage_example_runs():
    # The default cache on purpose: the models the notebooks trained in this run are reused.
    text = README.read_text()
    section = text[text.index("## Using pclast_lite") :]
    blocks = re.findall(r"```python\n(.*?)```", section, flags=re.DOTALL)
    assert blocks, "the README has no python example under 'Using pclast_lite'"
    namespace: dict = {}
    exec(compile(blocks[0], str(README), "exec"), namespace)
    assert 0.99 <= namespace["ds"].coverage() <= 1.0
    assert namespace["images"].shape == (512, 1, 100, 100)
    assert namespace["psi"].shape == (1000, namespace["model"].config.map_dim)
    assert namespace["phi_img"].shape == (512, namespace["model"].config.latent_dim)
    assert namespace["record"]["status"] == "ok", namespace["record"]["error"]
    assert 0.0 <= namespace["record"]["metrics"]["success_rate"] <= 100.0
