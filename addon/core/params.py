# SPDX-License-Identifier: GPL-3.0-or-later
"""A technique's public parameters, declared once (no ``bpy``).

Each technique's numpy reference declares its parameters as :class:`Param` objects; the
reference's checks, the node group's sockets, the sidebar's properties, the README's option
tables (``python -m bumpkit docs``) and the OSL scripts' metadata all read them (a test holds
every ``.osl`` file to the declarations).
"""

from dataclasses import dataclass


@dataclass(frozen=True)
class Param:
    """A public parameter: the one place its unit, default and range are stated.

    ``name`` is the socket and sidebar name; ``keyword`` the reference function's keyword and
    ``osl`` the OSL script's parameter name, where they exist.
    """

    name: str
    default: float
    min: float = -1e9
    max: float = 1e9
    unit: str = ""
    description: str = ""
    socket_type: str = "NodeSocketFloat"
    keyword: str = ""
    osl: str = ""

    def check(self, value):
        """Return ``value`` if within range (every component of a vector or colour), else raise
        ``ValueError`` naming the parameter."""
        components = value if hasattr(value, "__len__") else (value,)
        if not all(self.min <= component <= self.max for component in components):
            unit = f" {self.unit}" if self.unit else ""
            raise ValueError(f"{self.name}={value!r}: allowed is {self.min:g} to {self.max:g}{unit}")
        return value
