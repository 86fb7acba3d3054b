"""The face for plugin authors: hook markers, the contracts of each plugin kind, the kernel signatures.

Everything a shape, force, analyser, contact-model or exporter plugin needs from packbed is
imported from here (``from packbed.plugin import Shape, Param, hookimpl, PENETRATION_SIGNATURE``);
the submodules are where each piece is defined: ``hooks`` (pluggy markers, entry-point group),
``hookspecs`` (the hooks), ``shape``, ``force``, ``analyser``, ``contact_model`` (the contracts),
``registry`` and ``manager`` (how packbed collects plugins) and ``testing`` (:func:`check_shape`).
What a plugin's compiled kernels may import is :mod:`packbed.kernels.api`, re-exported here for
its signatures and
the ``kernel`` decorator.
"""

from packbed.config.schema import Param, ParamError
from packbed.kernels.api import (FIELD_FORCE_SIGNATURE, PENETRATION_SIGNATURE, STATE_FIELD_FORCE_SIGNATURE,
                                SURFACE_SIGNATURE, kernel)
from packbed.plugin.analyser import (Analyser, AnalysisContext, Column, Curve, ElementField, Scalar, Table,
                                     check_analyser)
from packbed.plugin.contact_model import ContactModel
from packbed.plugin.force import Force
from packbed.plugin.hooks import ENTRY_POINT_GROUP, PROJECT, hookimpl, hookspec
from packbed.plugin.shape import Shape
from packbed.plugin.testing import check_shape

__all__ = [
    "hookimpl",
    "hookspec",
    "PROJECT",
    "ENTRY_POINT_GROUP",
    "Shape",
    "Force",
    "Analyser",
    "AnalysisContext",
    "Scalar",
    "Curve",
    "Table",
    "ElementField",
    "Column",
    "ContactModel",
    "Param",
    "ParamError",
    "PENETRATION_SIGNATURE",
    "FIELD_FORCE_SIGNATURE",
    "STATE_FIELD_FORCE_SIGNATURE",
    "SURFACE_SIGNATURE",
    "kernel",
    "check_shape",
    "check_analyser",
]
