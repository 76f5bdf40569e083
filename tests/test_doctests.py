"""The Examples in the sampler module's public docstrings run and print what they say.

``samplers.create``, ``samplers.facts``, ``Sampler.sample``, ``Sampler.sample_dims`` and the
``samplers.analysis`` functions each carry an ``Examples`` section whose expected values
have a stated source (closed forms: the radical inverse, Warnock's formula, the star
discrepancy of one point; properties: batch independence, the (0, m, 2)-net property).
"""

import doctest
import importlib

import pytest

#: module -> the public functions whose docstrings must hold runnable examples
MODULES = {
    "samplers": [],
    "samplers.registry": ["create", "facts"],
    "samplers.base": ["Sampler.sample", "Sampler.sample_dims"],
    "samplers.analysis": [
        "l2_star_discrepancy",
        "star_discrepancy",
        "periodogram_2d",
        "periodogram",
        "elementary_intervals",
    ],
}
FLAGS = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE


@pytest.mark.parametrize("module", list(MODULES))
def test_docstring_examples_pass(module):
    mod = importlib.import_module(module)
    finder = doctest.DocTestFinder(exclude_empty=True)
    runner = doctest.DocTestRunner(optionflags=FLAGS)
    tests = {t.name.removeprefix(module + "."): t for t in finder.find(mod, module)}
    for name in MODULES[module]:
        assert name in tests and tests[name].examples, f"{module}.{name} has no Examples"
    out = []
    for t in tests.values():
        if t.examples:
            runner.run(t, out=out.append)
    res = runner.summarize(verbose=False)
    assert res.attempted > 0
    assert res.failed == 0, "".join(out)
