"""Set up and run one AvaFrame com1DFA case. Runs INSIDE AvaFrame's own virtual environment.

Called by ``benchmarks/avaframe_compare.py`` as ``AVAFRAME_PYTHON _avaframe_driver.py SPEC.json``;
never imported by pillarflow (AvaFrame pins NumPy < 2 and is not a dependency). The spec gives
the topography (AvaFrame's ``in3Utils.generateTopo``: ``IP`` inclined plane or ``HS`` hockey
stick), a rectangular release (shapefile with a ``thickness`` field), an optional rectangular
resistance (forest) area (shapefile in ``Inputs/RES``), the Voellmy friction, the density and
the resistance settings. The driver writes the avalanche directory, runs ``com1DFAMain`` in one
process, and prints one JSON line: the wall and CPU time of ``com1DFAMain`` and the paths of the
DEM and of the peak rasters (``ppr`` kPa, ``pfv`` m/s, ``pft`` m).
"""

from __future__ import annotations

import json
import pathlib
import sys
import time


def _rectangle_shapefile(path: pathlib.Path, box: list[float], thickness: float | None) -> None:
    """A one-feature polygon shapefile (pyshp, as AvaFrame's ``getReleaseArea`` writes it)."""
    import shapefile

    x0, x1, y0, y1 = box
    ring = [[x1, y0], [x1, y1], [x0, y1], [x0, y0], [x1, y0]]
    w = shapefile.Writer(str(path))
    w.field("ID", "C", "40")
    w.field("Name", "C", "40")
    if thickness is not None:
        w.field("thickness", "N", decimal=4)
        w.poly([ring])
        w.record("1", path.name, thickness)
    else:
        w.poly([ring])
        w.record("1", path.name)
    w.close()


def main(spec_path: str) -> int:
    spec = json.loads(pathlib.Path(spec_path).read_text())
    ava = pathlib.Path(spec["avalanche_dir"])

    from avaframe.com1DFA import com1DFA
    from avaframe.in3Utils import cfgUtils, generateTopo, initializeProject, logUtils

    initializeProject.initializeFolderStruct(str(ava), removeExisting=True)
    logUtils.initiateLogger(str(ava), "avaframe_compare")

    topo = cfgUtils.getModuleConfig(generateTopo, str(ava), toPrint=False, onlyDefault=True)
    for key, value in spec["topo"].items():
        topo["TOPO"][key] = str(value)
    for key, value in spec.get("demdata", {}).items():
        topo["DEMDATA"][key] = str(value)
    generateTopo.generateTopo(topo, str(ava))
    dem = sorted((ava / "Inputs").glob("*.asc"))[0]

    _rectangle_shapefile(ava / "Inputs" / "REL" / "rel", spec["release_box_m"],
                         float(spec["release_thickness_m"]))
    if spec.get("forest_box_m"):
        _rectangle_shapefile(ava / "Inputs" / "RES" / "forest", spec["forest_box_m"], None)

    main_cfg = cfgUtils.getGeneralConfig()
    main_cfg["MAIN"]["avalancheDir"] = str(ava)
    main_cfg["MAIN"]["nCPU"] = "1"
    main_cfg["FLAGS"]["savePlot"] = "False"
    main_cfg["FLAGS"]["createReport"] = "False"
    main_cfg["FLAGS"]["ReportDir"] = "False"
    main_cfg["FLAGS"]["showPlot"] = "False"

    cfg = cfgUtils.getModuleConfig(com1DFA, str(ava), toPrint=False, onlyDefault=True)
    for key, value in spec["com1dfa"].items():
        cfg["GENERAL"][key] = str(value)

    wall0, cpu0 = time.perf_counter(), _cpu_s()
    com1DFA.com1DFAMain(main_cfg, cfgInfo=cfg)
    wall = time.perf_counter() - wall0
    cpu = _cpu_s() - cpu0

    peak = ava / "Outputs" / "com1DFA" / "peakFiles"
    files = {}
    for kind in ("ppr", "pfv", "pft"):
        found = sorted(peak.glob(f"*_{kind}.asc")) or sorted(peak.glob(f"*_{kind}.tif"))
        files[kind] = str(found[0]) if found else None
    print(json.dumps({"wall_s": wall, "cpu_s": cpu, "dem": str(dem), "peak_files": files,
                      "avaframe_version": _version()}))
    return 0


def _cpu_s() -> float:
    """CPU seconds of this process and of its finished children (com1DFA's worker)."""
    import resource

    own = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def _version() -> str:
    try:
        from avaframe import version

        return str(version.getVersion())
    except Exception:  # noqa: BLE001 - the version string is informative only
        return "unknown"


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
