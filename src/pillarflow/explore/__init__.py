"""``pillarflow explore``: the model, the design question and the runs, in the browser.

A local Bokeh server (:mod:`pillarflow.explore.app`) with one view per module of
:mod:`pillarflow.explore.views`; the PATHs are read by :mod:`pillarflow.explore.loaders`.
Every callback is Python calling the library's API, so a number shown is the API's number.
Needs the optional extra ``explore`` (``pip install -e ".[explore]"``: bokeh).
"""

from __future__ import annotations

from .loaders import KINDS, detect_kind, load_paths

__all__ = ["KINDS", "detect_kind", "load_paths"]
