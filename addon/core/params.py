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

    ``name`` is the socket and sidebar name; ``keyword`` the reference function's keyword (and,
    as :attr:`flag`, the command-line option) and ``osl`` the OSL script's parameter name, where
    they exist. ``allowed`` states the allowed values in words where ``min … max`` does not say
    it all (sizes 2^m + 1, a list, a choice); :meth:`allowed_text` gives either.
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
    allowed: str = ""

    @property
    def flag(self):
        """The command-line option of the keyword: ``normal_strength`` → ``--normal-strength``."""
        return "--" + self.keyword.replace("_", "-")

    def allowed_text(self):
        """The allowed values as the help texts and tables show them: ``−1e6 … 1e6``."""
        return self.allowed or f"{number_text(self.min)} … {number_text(self.max)}"

    def check(self, value):
        """Return ``value`` if within range (every component of a vector or colour), else raise
        ``ValueError`` naming the parameter."""
        components = value if hasattr(value, "__len__") else (value,)
        if not all(self.min <= component <= self.max for component in components):
            unit = f" {self.unit}" if self.unit else ""
            raise ValueError(f"{self.name}={value!r}: allowed is {self.min:g} to {self.max:g}{unit}")
        return value


def number_text(value):
    """A number as the tables show it: ``1e6`` for 1000000.0, ``0.55``, ``33``, a whole number
    (an int) with all its digits; a typographic minus sign."""
    text = str(value) if isinstance(value, int) else f"{value:g}"
    text = text.replace("e+0", "e").replace("e+", "e").replace("e-0", "e-")
    return text.replace("-", "−")
