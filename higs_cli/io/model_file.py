"""The plant file that ``higs fit -o MODEL.yaml`` writes: the NI model plus the data it was fitted to."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any


def frd_block(plant_file: str | os.PathLike, model_path: str | os.PathLike) -> dict[str, Any] | None:
    """The source plant file's ``frd`` block with ``file`` rewritten relative to ``model_path``'s folder."""
    from higs_cli.data import resolve
    from higs_cli.io.yaml_fields import read_yaml

    src = resolve(plant_file, "plant")
    data = read_yaml(src)
    frd = dict(data.get("frd") or {}) if isinstance(data, dict) else {}
    if "file" not in frd:
        return None
    data_file = (Path(src).parent / str(frd["file"])).resolve()
    target = Path(model_path).resolve().parent
    try:
        rel = os.path.relpath(data_file, target)
    except ValueError:  # another drive: keep the absolute path
        rel = str(data_file)
    out = {"file": Path(rel).as_posix()}
    if "frequency_unit" in frd:
        out["frequency_unit"] = str(frd["frequency_unit"])
    return out


def fitted_plant_yaml(result: Any, frd: dict[str, Any] | None, *, tool_version: str = "",
                      inputs: tuple[str, ...] = (), outputs: tuple[str, ...] = ()) -> str:
    """Plant YAML of ``result.plant.ss`` at full precision (``repr`` of every float)."""
    import yaml

    ss = result.plant.ss
    poles = ", ".join(f"{p.freq_rad_s:.6g} rad/s (zeta {p.zeta:.3g})" if p.kind == "mode" else
                      ("rigid body" if p.kind == "rigid_body" else f"real {p.freq_rad_s:.6g} rad/s")
                      for p in result.poles)
    mis = result.misfit
    data: dict[str, Any] = {
        "name": result.plant.name,
        "description": (f"NI model fitted by higs fit ({result.method}, order {result.order}: {poles}); "
                        f"median misfit {mis['median_rel']:.3g}, max {mis['max_rel']:.3g} "
                        f"(relative, over the fitted points)"),
        "source": f"higs fit {tool_version}".strip() + f" from {result.plant.frd.source if result.plant.frd else 'data'}",
        "state_space": {k: [[float(v) for v in row] for row in M] for k, M in
                        (("A", ss.A), ("B", ss.B), ("C", ss.C), ("D", ss.D))},
    }
    if frd is not None:
        data["frd"] = frd
    if inputs:
        data["inputs"] = list(inputs)
    if outputs:
        data["outputs"] = list(outputs)
    head = ("# Written by `higs fit`: an NI model fitted to the data in the frd block (kept, so that\n"
            "# `higs certify` on this file also reports model/data agreement). Numbers at full precision.\n")
    return head + yaml.safe_dump(data, sort_keys=False, default_flow_style=None, width=120)
