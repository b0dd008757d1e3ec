"""Ground motions: read records, process them into a table reference, scale it to the envelope.

    gm = load("kobe")                       # or a path: .AT2, .csv, .txt
    ref = process(gm)                       # t, x, v, a at 1 kHz, starting and ending at rest
    fit = fit_scale(ref, default_envelope())
    ref = apply(ref, fit.factor)            # fit.binding_limit says which limit set the factor

See docs/motions.md for the processing chain, the filter corners and the built-in names.
"""

from shaketable.motions.library import DEFAULT, LibraryEntry, catalog, entry, load, names
from shaketable.motions.processing import Reference, process
from shaketable.motions.readers import GroundMotion, read
from shaketable.motions.scaling import (
    Envelope,
    ScaleFit,
    apply,
    check,
    compress_time,
    default_envelope,
    fit_scale,
)

__all__ = [
    "DEFAULT",
    "Envelope",
    "GroundMotion",
    "LibraryEntry",
    "Reference",
    "ScaleFit",
    "apply",
    "catalog",
    "check",
    "compress_time",
    "default_envelope",
    "entry",
    "fit_scale",
    "load",
    "names",
    "process",
    "read",
]
