"""The shader files: where they are found, and compile-time defines."""

from __future__ import annotations

from pathlib import Path

from lipgl.errors import RenderError

__all__ = ["VERTEX_SHADER", "FRAGMENT_SHADER", "shader_dirs", "load_shader", "with_defines"]

VERTEX_SHADER = "warp.vert"
FRAGMENT_SHADER = "blend.frag"


def shader_dirs() -> list[Path]:
    """Folders searched for shader files, in order.

    The installed wheel ships them as ``lipgl/shaders/``; a source checkout keeps
    them in the top-level ``shaders/`` next to the ``lipgl`` package.
    """
    package = Path(__file__).resolve().parents[1]  # lipgl/, from lipgl/gl/shaders.py
    return [package / "shaders", package.parent / "shaders"]


def load_shader(name: str) -> str:
    """Return the source of shader file ``name`` (e.g. ``"warp.vert"``).

    Raises
    ------
    RenderError
        If no folder of :func:`shader_dirs` has the file.
    """
    dirs = shader_dirs()
    for folder in dirs:
        path = folder / name
        if path.is_file():
            return path.read_text(encoding="utf-8")
    tried = ", ".join(str(d / name) for d in dirs)
    raise RenderError(
        f"shader {name!r} not found (tried {tried}); the lipgl installation is incomplete: "
        "reinstall lipgl (`pip install --force-reinstall lipgl`), or run from a source "
        "checkout that has the top-level shaders/ folder"
    )


def with_defines(source: str, defines: dict[str, int]) -> str:
    """Insert ``#define NAME VALUE`` lines right after the ``#version`` line of ``source``.

    GLSL requires ``#version`` to come first, so the compile-time constants
    (the number of bases M) cannot simply be prepended.
    """
    lines = source.splitlines(keepends=True)
    for i, line in enumerate(lines):
        if line.lstrip().startswith("#version"):
            block = "".join(f"#define {k} {v}\n" for k, v in defines.items())
            return "".join(lines[: i + 1]) + block + "".join(lines[i + 1 :])
    raise RenderError("shader source has no #version line; the shader file is damaged")
