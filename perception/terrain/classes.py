"""Generic terrain classes T_C (Eq. 4.1) and the map from sub-terrain labels to them (Table 5.1).

A sub-terrain label names what the robot walks on, as recorded in a dataset:

* ``"asphalt"`` — one terrain under all six legs;
* ``"<left>-<right>"`` — a border, ``<left>`` under the left legs (LF, LM, LR) and ``<right>``
  under the right legs, e.g. ``"asphalt-grass"``: asphalt left, grass right. Terrain names
  therefore must not contain ``-`` (use ``_``: ``"wet_asphalt"``).

Which terrains are *road* is a property of the world (asphalt in the park, wood in the lab, the
asphalt road of the gravel world, whose road-coloured gravel verge is not road), so the map is
data: a :class:`ClassMap` holds the set of road terrains plus explicit per-label overrides, and
is stored inside the trained model. The rule
(§4.2.1, Fig. 5.2, Fig. 5.3):

=================  ==================  ==============
left legs on       right legs on       generic class
=================  ==================  ==============
road               road                On
off road           off road            Off
road               off road            Off_right  (the right legs are off the road)
off road           road                Off_left
=================  ==================  ==============
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from enum import StrEnum


class TerrainClass(StrEnum):
    """A generic terrain class of T_C (Eq. 4.1), named as in the seed."""

    ON = "On"
    OFF = "Off"
    OFF_LEFT = "Off_left"
    OFF_RIGHT = "Off_right"


#: Eq. 4.1, in this order everywhere (reports, confusion matrices, JSON).
GENERIC_CLASSES: tuple[str, ...] = tuple(c.value for c in TerrainClass)

#: Road terrains of the shipped worlds (server/robot/sim/worlds): asphalt in the parks (also in
#: park-gravel, whose grey gravel verge is off road), wood in the lab (Fig. 5.2).
DEFAULT_ROAD_TERRAINS: frozenset[str] = frozenset({"asphalt", "wood"})


class ClassMapError(ValueError):
    """A sub-terrain label that cannot be mapped to a generic class."""


@dataclass(frozen=True)
class ClassMap:
    """Sub-terrain label -> generic class (Table 5.1, Fig. 5.2, 5.3).

    ``road``: terrain names that count as the road. ``overrides``: label -> generic class,
    consulted first (for a label the left/right rule would get wrong).
    """

    road: frozenset[str] = DEFAULT_ROAD_TERRAINS
    overrides: Mapping[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "road", frozenset(self.road))
        for label, cls in self.overrides.items():
            if cls not in GENERIC_CLASSES:
                raise ClassMapError(f"class map: label {label!r} -> {cls!r} is not one of {GENERIC_CLASSES}")

    def generic(self, label: str) -> str:
        """The generic class (a string of GENERIC_CLASSES) of one sub-terrain label."""
        if label in self.overrides:
            return self.overrides[label]
        if not isinstance(label, str) or not label.strip():
            raise ClassMapError(f"empty sub-terrain label {label!r}")
        parts = label.split("-")
        if len(parts) == 1:
            left = right = parts[0]
        elif len(parts) == 2 and all(parts):
            left, right = parts
        else:
            raise ClassMapError(f"sub-terrain label {label!r} is neither 'terrain' nor 'left-right'")
        left_on, right_on = left in self.road, right in self.road
        if left_on and right_on:
            return TerrainClass.ON.value
        if not left_on and not right_on:
            return TerrainClass.OFF.value
        return TerrainClass.OFF_RIGHT.value if left_on else TerrainClass.OFF_LEFT.value

    def map(self, labels: Iterable[str]) -> list[str]:
        return [self.generic(lab) for lab in labels]

    def to_dict(self) -> dict:
        return {"road": sorted(self.road), "overrides": dict(self.overrides)}

    @classmethod
    def from_dict(cls, d: Mapping) -> ClassMap:
        return cls(road=frozenset(d.get("road", ())), overrides=dict(d.get("overrides", {})))
