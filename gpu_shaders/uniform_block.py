"""Uniform blocks declared once: from one ordered list of members (name, GLSL type, array
length, comment) come both the GLSL struct a shader's create-info declares and each
member's place among the float32 values the Python side fills and uploads.

The layout is std140 with mat4 and vec4 members only: each (and each element of their
arrays) is 16-byte aligned and a multiple of 16 bytes long, so no member is padded and the
floats follow one another in declaration order. A block refuses any other type rather than
compute the padding that std140 gives scalars, vec2 and vec3.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# Floats of one member (of one element of an array) in std140, for the types a block holds.
STD140_FLOATS = {"mat4": 16, "vec4": 4}


@dataclass(frozen=True)
class Member:
    """One member: ``length`` None for a single value, else the array's length; ``comment``
    says what it holds and in which units (it goes into the GLSL)."""

    name: str
    glsl_type: str
    length: int | None = None
    comment: str = ""

    @property
    def floats(self) -> int:
        """Floats the member takes in the block."""
        return STD140_FLOATS[self.glsl_type] * (1 if self.length is None else self.length)

    def declaration(self) -> str:
        """The member's GLSL declaration (``vec4 light[3];``), without its comment."""
        array = "" if self.length is None else f"[{self.length}]"
        return f"{self.glsl_type} {self.name}{array};"


@dataclass(frozen=True)
class UniformBlock:
    """A std140 uniform block of mat4 and vec4 members; ``struct``: the GLSL type's name."""

    struct: str
    members: tuple[Member, ...]

    def __post_init__(self):
        names = [m.name for m in self.members]
        if len(set(names)) != len(names):
            raise ValueError(f"uniform block {self.struct}: a member name is repeated ({', '.join(names)})")
        for m in self.members:
            if m.glsl_type not in STD140_FLOATS:
                raise ValueError(
                    f"uniform block {self.struct}: {m.name} is a {m.glsl_type}; only "
                    f"{', '.join(STD140_FLOATS)} keep std140 free of padding"
                )
            if m.length is not None and m.length < 1:
                raise ValueError(f"uniform block {self.struct}: {m.name} has {m.length} elements")

    @property
    def offsets(self) -> dict[str, int]:
        """Each member's first float in the block, by name (the floats before it)."""
        starts = np.cumsum([0] + [m.floats for m in self.members[:-1]])
        return {m.name: int(start) for m, start in zip(self.members, starts, strict=True)}

    @property
    def floats(self) -> int:
        """The block's length in floats."""
        return sum(m.floats for m in self.members)

    def glsl(self) -> str:
        """The GLSL struct, one member a line with its comment (for ``typedef_source``)."""
        width = max(len(m.declaration()) for m in self.members)
        lines = [
            f"  {m.declaration():<{width}} /* {m.comment} */" if m.comment else f"  {m.declaration()}"
            for m in self.members
        ]
        return "\nstruct {} {{\n{}\n}};\n".format(self.struct, "\n".join(lines))

    def zeros(self) -> np.ndarray:
        """The block's values, all 0: (floats,) float32, to fill through ``member``."""
        return np.zeros(self.floats, dtype=np.float32)

    def member(self, values: np.ndarray, name: str) -> np.ndarray:
        """The floats of member ``name`` within ``values`` (from ``zeros``), a view to fill:
        (16,) a mat4 (column-major: a NumPy matrix's ``.T.ravel()``), (4,) a vec4, and an
        array's (length, 16) or (length, 4), one row an element."""
        m = next(m for m in self.members if m.name == name)
        start = self.offsets[name]
        view = values[start : start + m.floats]
        return view if m.length is None else view.reshape(m.length, STD140_FLOATS[m.glsl_type])
