"""tools/controller_ab.py and tools/wbc_ab.py (tools/ab_trees.py): their bad input, refused in one line before
anything runs."""
import importlib.util
import pathlib
import sys

import pytest

_TOOLS = pathlib.Path(__file__).resolve().parents[1] / "tools"
_REPO = str(_TOOLS.parent)
sys.path.insert(0, str(_TOOLS))      # (the tools import their shared module, as scripts do)


def _load(name):
    spec = importlib.util.spec_from_file_location(name, _TOOLS / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.parametrize("name", ["controller_ab", "wbc_ab"])
@pytest.mark.parametrize("argv, what", [(["/nonexistent", _REPO], "not a checkout"),
                                        ([_REPO, _REPO, "--rounds", "0"], "--rounds")])
def test_bad_trees_and_rounds_are_refused(name, argv, what):
    with pytest.raises(SystemExit, match=what):
        _load(name).main(argv)
