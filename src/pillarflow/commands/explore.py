"""``pillarflow explore``: a local, offline web app over the model, design and runs."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..errors import ParameterError
from ._common import add_json_flag


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "explore",
        help="interactive explorer in the browser (model, design, lab, terrain, ensemble)",
        description="Serve a local web app (Bokeh, on 127.0.0.1 only, every script served "
        "from the installed package: works offline) with the model and design views on the "
        "paper's values, and a view for each PATH: a reproduce output folder, a simulate lab "
        "NetCDF, a simulate terrain output folder, an ensemble output folder, a fits.json or "
        "a flow-table CSV. Prints the URL and serves until interrupted (Ctrl-C). Needs the "
        "explore extra: pip install -e \".[explore]\".",
    )
    p.add_argument("paths", nargs="*", metavar="PATH",
                   help="outputs to explore (two terrain runs: their difference too)")
    p.add_argument("--port", type=int, default=0,
                   help="TCP port on 127.0.0.1 (default 0: a free port)")
    p.add_argument("--no-browser", dest="browser", action="store_false",
                   help="do not open a web browser; just print the URL")
    p.add_argument("--export-dir", type=Path, default=Path("explore_export"),
                   help="folder the export buttons write PNG and CSV files into "
                        "(default ./explore_export)")
    add_json_flag(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if not 0 <= args.port <= 65535:
        raise ParameterError(f"port = {args.port!r} is out of range; valid range: 0 <= port "
                             "<= 65535 (0: a free port)")
    try:
        import bokeh  # noqa: F401
    except ImportError:
        raise ParameterError("explore needs bokeh (the explore extra): pip install -e "
                             "\".[explore]\"") from None
    from ..explore.app import Context, available_views, make_server
    from ..explore.loaders import load_paths

    loaded = load_paths(list(args.paths))
    ctx = Context(loaded=loaded, export_dir=args.export_dir.resolve())
    try:
        server = make_server(ctx, args.port)
    except OSError as exc:
        raise ParameterError(f"port = {args.port!r} cannot be used ({exc.strerror or exc}); "
                             "valid: a free port, or 0 for any") from None
    url = f"http://127.0.0.1:{server.port}/"
    views = available_views(loaded)
    if args.json:
        import json

        print(json.dumps({"url": url, "views": {v: f"{url}{v}" for v in views},
                    "sources": [{"kind": k, "path": p} for k, p in loaded.sources],
                    "export_dir": str(ctx.export_dir)}))
    else:
        print(url)
    sys.stdout.flush()
    print(f"pillarflow explore: serving {', '.join(views)} on {url} (Ctrl-C stops)",
          file=sys.stderr)
    if args.browser:
        import webbrowser

        server.io_loop.add_callback(lambda: webbrowser.open(url))
    try:
        server.io_loop.start()
    except KeyboardInterrupt:
        pass
    finally:
        server.stop()
    return 0
