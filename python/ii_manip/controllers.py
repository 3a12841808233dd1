"""The controllers, as the Python side knows them: for each name its gains class, a label for
reports and legends, and a plot style.

The names come from the compiled core (``ii_manip._ii_core.CONTROLLERS``), which also fixes
each controller's gain names and their order; this module adds what only Python needs. Every
module of the package that deals with a controller's name or gains reads :data:`REGISTRY`, so a
new controller takes one entry in the core's table, one gains class in :mod:`ii_manip.params`
and one entry here.

Examples
--------
>>> from ii_manip.controllers import REGISTRY
>>> REGISTRY["bs"].gains.__name__, REGISTRY["bs"].gain_names[:3]
('BSGains', ('c1', 'c2', 'c3'))
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, cast

from . import _ii_core
from .params import BSGains, IIExtGains, IIGains

__all__ = ["ControllerInfo", "REGISTRY", "flat_gain_names"]


@dataclass(frozen=True)
class ControllerInfo:
    """One controller of :data:`REGISTRY`.

    Attributes
    ----------
    name : str
        The name it is selected by (``controller=...``).
    gains : type
        Its gains class; ``gains=`` takes an instance of it (or None for its defaults).
    label : str
        Its name in reports, tables and legends.
    style : Mapping
        Matplotlib line properties of its curves.
    """

    name: str
    gains: type
    label: str
    style: Mapping[str, Any]

    @property
    def gain_names(self) -> tuple[str, ...]:
        """Its gains' names in the order the core takes them (``CONTROLLER_GAINS``)."""
        return tuple(_ii_core.CONTROLLER_GAINS[self.name])

    @property
    def state_dim(self) -> int:
        """The length of its closed-loop state with its default gains
        (``CONTROLLER_STATE_DIM``); see :meth:`state_dim_of` for given gains."""
        return int(_ii_core.CONTROLLER_STATE_DIM[self.name])

    def state_dim_of(self, gains: Any = None) -> int:
        """The length of its closed-loop state under ``gains`` (an instance of its gains
        class, or None for the defaults): :attr:`state_dim`, and one more column, last, where
        the gains estimate a load torque (``k_load > 0``).

        Examples
        --------
        >>> from ii_manip.params import IIGains
        >>> REGISTRY["ii"].state_dim_of(None), REGISTRY["ii"].state_dim_of(IIGains(k_load=1.0))
        (6, 7)
        """
        if gains is None:
            return self.state_dim
        if not isinstance(gains, self.gains):
            raise TypeError(
                f"gains: controller {self.name!r} takes {self.gains.__name__} (or None), "
                f"got {type(gains).__name__}"
            )
        flat = list(cast(Any, gains).as_tuple())
        return int(_ii_core.state_dim(controller=cast(Any, self.name), gains=flat))


_LINE = {"linewidth": 1.9}

_ENTRIES = (
    ControllerInfo(
        name="ii",
        gains=IIGains,
        label="I&I, re-derived law (ii)",
        style={"color": "tab:blue", "linestyle": "-", **_LINE},
    ),
    ControllerInfo(
        name="ii_paper",
        gains=IIGains,
        label="I&I, law as printed (ii_paper)",
        style={"color": "tab:orange", "linestyle": "-.", **_LINE},
    ),
    ControllerInfo(
        name="bs",
        gains=BSGains,
        label="adaptive backstepping (bs)",
        style={"color": "tab:green", "linestyle": "-", **_LINE},
    ),
    ControllerInfo(
        name="ii_ext",
        gains=IIExtGains,
        label="I&I adapting theta3 (ii_ext)",
        style={"color": "tab:purple", "linestyle": "--", **_LINE},
    ),
)


def _registry(entries: tuple[ControllerInfo, ...]) -> Mapping[str, ControllerInfo]:
    core = tuple(_ii_core.CONTROLLERS)
    names = tuple(e.name for e in entries)
    if names != core:
        missing = [c for c in core if c not in names]
        extra = [c for c in names if c not in core]
        raise ImportError(
            f"ii_manip.controllers: the compiled core lists the controllers {core}, the Python "
            f"registry {names} (missing here: {missing}, unknown to the core: {extra}); "
            "rebuild the extension (pip install -e .) or bring the registry up to date"
        )
    return MappingProxyType({e.name: e for e in entries})


#: Every controller by name, in the order of ``ii_manip.CONTROLLERS``.
REGISTRY: Mapping[str, ControllerInfo] = _registry(_ENTRIES)


def flat_gain_names(gains_class: type) -> tuple[str, ...]:
    """The names of a gains class's values in the order of its ``as_tuple()``.

    A field holding a tuple (``BSGains.c``) stands for one value per item, named with the
    field's name and the item's number from 1 (``c1, c2, c3``); any other field for one value.

    Parameters
    ----------
    gains_class : type
        A gains dataclass of :mod:`ii_manip.params`.

    Returns
    -------
    tuple of str

    Examples
    --------
    >>> flat_gain_names(BSGains)
    ('c1', 'c2', 'c3', 'gamma1', 'gamma2', 'gamma3', 'theta3_min', 'gamma_load')
    """
    names: list[str] = []
    for field in dataclasses.fields(gains_class):
        default = field.default
        if isinstance(default, tuple):
            names.extend(f"{field.name}{i}" for i in range(1, len(default) + 1))
        else:
            names.append(field.name)
    return tuple(names)
