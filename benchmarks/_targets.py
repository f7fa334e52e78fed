"""One wording for a benchmark's figure against its target: met or missed, said outright."""

from __future__ import annotations


def verdict(value: float, target: float, unit: str = "", *, higher_is_better: bool = True,
            fmt: str = ".3g") -> str:
    """``"12.7 M/s — below the 60 M/s target"`` or ``"61.2 M/s — meets the >= 60 M/s target"``.

    Parameters
    ----------
    value, target : float
        The measured figure and the target, in the same unit.
    unit : str
        The unit printed after both numbers ("" for a ratio, "x", "s", "%" ...).
    higher_is_better : bool
        True when the target is a lower bound (throughput), False for an upper bound (time).
    """
    u = unit if not unit or unit in ("x", "%") else f" {unit}"
    shown = f"{value:{fmt}}{u}"
    bound = f"{target:{fmt}}{u}"
    if higher_is_better:
        ok = value >= target
        return (f"{shown} — meets the >= {bound} target" if ok
                else f"{shown} — below the {bound} target (missed)")
    ok = value <= target
    return (f"{shown} — meets the <= {bound} target" if ok
            else f"{shown} — above the {bound} target (missed)")
