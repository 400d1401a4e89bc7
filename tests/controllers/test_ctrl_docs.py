"""The README example and the docstring examples of the public classes run."""

import doctest
import re
from pathlib import Path

import pytest

import controllers.adaptive
import controllers.fnn
import controllers.pd

README = Path(__file__).resolve().parents[2] / "controllers" / "README.md"


def test_readme_example_runs():
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)
    assert blocks
    for code in blocks:
        exec(compile(code, str(README), "exec"), {})


@pytest.mark.parametrize("module", [controllers.pd, controllers.adaptive, controllers.fnn])
def test_docstring_examples(module):
    result = doctest.testmod(module, extraglobs={"np": __import__("numpy")})
    assert result.attempted > 0 and result.failed == 0
