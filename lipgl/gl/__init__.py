"""The OpenGL layer: the headless context, the GIL-free read-back and the one-pass Renderer.

moderngl is imported only when a context is made, so importing this package is cheap.
"""

from lipgl.gl.renderer import Renderer

__all__ = ["Renderer"]
