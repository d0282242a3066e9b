"""The top-level API's documentation: every function in ``cameo_mcmc.__all__`` has numpydoc
Parameters and Returns sections, every class an Attributes (or Parameters) section."""

import inspect

import cameo_mcmc as cm


def _undocumented(names):
    out = []
    for name in names:
        obj = getattr(cm, name)
        if inspect.ismodule(obj) or isinstance(obj, str):
            continue
        doc = inspect.getdoc(obj) or ""
        if inspect.isclass(obj):
            ok = "Attributes\n----------" in doc or "Parameters\n----------" in doc
        else:
            ok = "Parameters\n----------" in doc and "Returns\n-------" in doc
        if not ok:
            out.append(name)
    return out


def test_every_public_name_has_numpydoc_sections():
    """Fails when a function or class joins the top-level API without its Parameters / Returns
    (or Attributes) sections, or a docstring loses them."""
    assert _undocumented(cm.__all__) == []


def test_the_check_sees_a_name_without_sections(monkeypatch):
    """The check itself: a planted public function with a one-line docstring is caught."""
    def planted(x):
        """One line only."""
        return x

    monkeypatch.setattr(cm, "planted", planted, raising=False)
    assert _undocumented(["planted"]) == ["planted"]
