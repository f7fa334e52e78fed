"""The Bokeh server application of ``pillarflow explore``: one document per view.

Routes: ``/`` (every view available, as tabs), and one route per view (``/model``,
``/design``, ``/terrain``, ``/lab``, ``/ensemble``) for a single view in its own page. The
server listens on 127.0.0.1 only and serves BokehJS and its styles from the installed
``bokeh`` package (``resources = "server"``): no CDN, no tile server, works offline.
"""

from __future__ import annotations

import os
import socket
from dataclasses import dataclass
from importlib import import_module
from pathlib import Path
from typing import Any

from .loaders import Loaded

VIEWS = ("model", "design", "terrain", "lab", "ensemble")
"""Every view, in tab order."""


@dataclass
class Context:
    """What every view's builder receives: the loaded PATHs and where exports go."""

    loaded: Loaded
    export_dir: Path


def available_views(loaded: Loaded) -> list[str]:
    """The views the loaded PATHs give (model and design always)."""
    out = ["model", "design"]
    if loaded.terrain:
        out.append("terrain")
    if loaded.lab:
        out.append("lab")
    if loaded.ensemble:
        out.append("ensemble")
    return out


def build_view(ctx: Context, view: str) -> tuple[str, Any]:
    """``(title, layout)`` of one view."""
    module = import_module(f".views.{view}", __package__)
    return module.build(ctx)


def make_document(ctx: Context, views: list[str]):
    """A function filling a Bokeh document with ``views`` (tabs when several)."""

    def fill(doc: Any) -> None:
        from bokeh.models import TabPanel, Tabs

        built = [build_view(ctx, v) for v in views]
        if len(built) == 1:
            title, layout = built[0]
            doc.add_root(layout)
        else:
            title = "pillarflow explore"
            doc.add_root(Tabs(tabs=[TabPanel(child=lay, title=t) for t, lay in built],
                              name="tabs"))
        doc.title = f"pillarflow explore: {title}"

    return fill


def free_port() -> int:
    """A TCP port free on 127.0.0.1 now (the OS's choice)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def make_server(ctx: Context, port: int = 0) -> Any:
    """A started-but-not-running Bokeh server on 127.0.0.1 (``port`` 0: a free one)."""
    os.environ["BOKEH_RESOURCES"] = "server"  # BokehJS from this server, never a CDN
    from bokeh.application import Application
    from bokeh.application.handlers.function import FunctionHandler
    from bokeh.server.server import Server

    views = available_views(ctx.loaded)
    apps = {"/": Application(FunctionHandler(make_document(ctx, views)))}
    for v in views:
        apps[f"/{v}"] = Application(FunctionHandler(make_document(ctx, [v])))
    port = port or free_port()
    origins = [f"127.0.0.1:{port}", f"localhost:{port}"]
    server = Server(apps, port=port, address="127.0.0.1", allow_websocket_origin=origins,
                    num_procs=1, use_xheaders=False)
    server.start()
    return server
